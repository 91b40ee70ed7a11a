/* ltc_wav: LTC encoded by libltc into a WAV file (S16 mono), for the ltc VM scenario
 * (tests/vm/scenarios/ltc.sh plays it into snd-aloop with aplay). Built and run on the host by
 * tests/vm/host/ltc-prepare.sh:
 *     ltc_wav OUT.wav RATE FPS HH:MM:SS:FF SECONDS
 * The LTC starts at the first sample with timecode HH:MM:SS:FF and runs for SECONDS. */
#include <ltc.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void put32(FILE* f, uint32_t v) {
    unsigned char b[4] = {v & 0xff, (v >> 8) & 0xff, (v >> 16) & 0xff, (v >> 24) & 0xff};
    fwrite(b, 1, 4, f);
}
static void put16(FILE* f, uint16_t v) {
    unsigned char b[2] = {v & 0xff, (v >> 8) & 0xff};
    fwrite(b, 1, 2, f);
}

int main(int argc, char** argv) {
    if (argc != 6) {
        fprintf(stderr, "usage: ltc_wav OUT.wav RATE FPS HH:MM:SS:FF SECONDS\n");
        return 2;
    }
    const int rate = atoi(argv[2]), fps = atoi(argv[3]), seconds = atoi(argv[5]);
    int h, m, s, fr;
    if (sscanf(argv[4], "%d:%d:%d:%d", &h, &m, &s, &fr) != 4 || rate <= 0 || fps <= 0) {
        fprintf(stderr, "ltc_wav: bad arguments\n");
        return 2;
    }
    const enum LTC_TV_STANDARD standard =
        fps == 25 ? LTC_TV_625_50 : fps == 24 ? LTC_TV_FILM_24 : LTC_TV_525_60;
    LTCEncoder* enc = ltc_encoder_create(rate, fps, standard, 0);
    SMPTETimecode st;
    memset(&st, 0, sizeof st);
    strcpy(st.timezone, "+0000");
    st.years = 26;
    st.months = 12;
    st.days = 24;
    st.hours = (unsigned char)h;
    st.mins = (unsigned char)m;
    st.secs = (unsigned char)s;
    st.frame = (unsigned char)fr;
    ltc_encoder_set_timecode(enc, &st);

    FILE* f = fopen(argv[1], "wb");
    if (!f) {
        perror(argv[1]);
        return 1;
    }
    fwrite("RIFF\0\0\0\0WAVEfmt ", 1, 16, f);
    put32(f, 16);
    put16(f, 1);         /* PCM */
    put16(f, 1);         /* mono */
    put32(f, (uint32_t)rate);
    put32(f, (uint32_t)rate * 2);
    put16(f, 2);
    put16(f, 16);
    fwrite("data\0\0\0\0", 1, 8, f);
    uint32_t samples = 0;
    for (int k = 0; k < seconds * fps; ++k) {
        ltc_encoder_encode_frame(enc);
        ltcsnd_sample_t* buf = NULL;
        const int n = ltc_encoder_get_bufferptr(enc, &buf, 1);
        for (int i = 0; i < n; ++i) put16(f, (uint16_t)(int16_t)(((int)buf[i] - 128) * 200));
        samples += (uint32_t)n;
        ltc_encoder_inc_timecode(enc);
    }
    fseek(f, 4, SEEK_SET);
    put32(f, 36 + samples * 2);
    fseek(f, 40, SEEK_SET);
    put32(f, samples * 2);
    fclose(f);
    ltc_encoder_free(enc);
    printf("ltc_wav: %s: %u samples at %d Hz, LTC %d fps from %s\n", argv[1], samples, rate, fps,
           argv[4]);
    return 0;
}
