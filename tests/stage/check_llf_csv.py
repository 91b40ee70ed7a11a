#!/usr/bin/python3
"""Reads a Live Link Face CSV the way Unreal's Live Link Face importer does, independently of
facebox's code: the rules below come from the app's file format, not from facebox's writer.

  - the first header is exactly "Timecode", the second exactly "BlendShapeCount";
  - then the 61 value names, in Live Link Face's order (protocols.md section 1);
  - every row has exactly as many columns as the header;
  - every row's first field is a timecode hh:mm:ss:ff.mmm (frames below the rate), its second
    the count 61, then 61 numbers;
  - timecodes never go backwards.

Usage: check_llf_csv.py FILE.csv [--rate N] [--rows N] [--first-timecode hh:mm:ss:ff]
Prints a one-line summary (rows, first and last timecode); exits 1 with the reason otherwise.
"""
import argparse
import csv
import math
import re
import sys

NAMES = """EyeBlinkLeft EyeLookDownLeft EyeLookInLeft EyeLookOutLeft EyeLookUpLeft
EyeSquintLeft EyeWideLeft EyeBlinkRight EyeLookDownRight EyeLookInRight EyeLookOutRight
EyeLookUpRight EyeSquintRight EyeWideRight JawForward JawLeft JawRight JawOpen MouthClose
MouthFunnel MouthPucker MouthLeft MouthRight MouthSmileLeft MouthSmileRight MouthFrownLeft
MouthFrownRight MouthDimpleLeft MouthDimpleRight MouthStretchLeft MouthStretchRight
MouthRollLower MouthRollUpper MouthShrugLower MouthShrugUpper MouthPressLeft MouthPressRight
MouthLowerDownLeft MouthLowerDownRight MouthUpperUpLeft MouthUpperUpRight BrowDownLeft
BrowDownRight BrowInnerUp BrowOuterUpLeft BrowOuterUpRight CheekPuff CheekSquintLeft
CheekSquintRight NoseSneerLeft NoseSneerRight TongueOut HeadYaw HeadPitch HeadRoll LeftEyeYaw
LeftEyePitch LeftEyeRoll RightEyeYaw RightEyePitch RightEyeRoll""".split()
assert len(NAMES) == 61

TIMECODE = re.compile(r"^(\d\d):(\d\d):(\d\d):(\d\d)\.(\d\d\d)$")


def fail(why):
    print("check_llf_csv: " + why, file=sys.stderr)
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--rate", type=int, default=0, help="the timecode rate (frames < rate)")
    ap.add_argument("--rows", type=int, default=-1, help="the number of rows expected")
    ap.add_argument("--first-timecode", default="", help="hh:mm:ss:ff the first row must have")
    args = ap.parse_args()
    with open(args.file, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        fail("empty file")
    header = rows[0]
    if header[:2] != ["Timecode", "BlendShapeCount"]:
        fail("first headers are %r, not ['Timecode', 'BlendShapeCount']" % header[:2])
    if header[2:] != NAMES:
        fail("names differ from Live Link Face's: %r" % header[2:])
    previous = -1.0
    for n, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            fail("line %d has %d columns, the header %d" % (n, len(row), len(header)))
        m = TIMECODE.match(row[0])
        if not m:
            fail("line %d: timecode %r is not hh:mm:ss:ff.mmm" % (n, row[0]))
        h, mi, s, fr, ms = (int(x) for x in m.groups())
        if h > 23 or mi > 59 or s > 59 or (args.rate and fr >= args.rate):
            fail("line %d: timecode %r out of range" % (n, row[0]))
        if row[1] != "61":
            fail("line %d: BlendShapeCount %r, not 61" % (n, row[1]))
        for v in row[2:]:
            x = float(v)
            if not math.isfinite(x):
                fail("line %d: value %r" % (n, v))
        rate = args.rate or 60
        t = ((h * 60 + mi) * 60 + s) * rate + fr + ms / 1000.0
        if t < previous:
            fail("line %d: timecode %s goes backwards" % (n, row[0]))
        previous = t
    count = len(rows) - 1
    if args.rows >= 0 and count != args.rows:
        fail("%d rows, expected %d" % (count, args.rows))
    if args.first_timecode and count > 0 and not rows[1][0].startswith(args.first_timecode):
        fail("first timecode %s, expected %s" % (rows[1][0], args.first_timecode))
    print("%d rows, %s .. %s" % (count, rows[1][0] if count else "-", rows[-1][0] if count else "-"))


if __name__ == "__main__":
    main()
