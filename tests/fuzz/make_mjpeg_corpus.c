#include <turbojpeg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
static void write(const char* name, const unsigned char* data, unsigned long size, int full_range) {
    FILE* f = fopen(name, "wb");
    fputc(full_range ? '1' : '0', f);
    fwrite(data, 1, size, f);
    fclose(f);
}
int main(void) {
    int w = 16, h = 8;
    unsigned char rgb[16 * 8 * 3];
    for (int y = 0; y < h; ++y) for (int x = 0; x < w; ++x) {
        unsigned char* p = rgb + 3 * (y * w + x);
        p[0] = (unsigned char)(x * 16); p[1] = (unsigned char)(y * 32); p[2] = (x < 8) ? 200 : 20;
    }
    struct { const char* name; int samp; int flags; int quality; int w; int h; int full; } jobs[] = {
        {"s420.jpg", TJSAMP_420, 0, 75, 16, 8, 1},
        {"s422.jpg", TJSAMP_422, 0, 75, 16, 8, 1},
        {"s444.jpg", TJSAMP_444, 0, 90, 16, 8, 0},
        {"gray.jpg", TJSAMP_GRAY, 0, 50, 16, 8, 1},
        {"s440.jpg", TJSAMP_440, 0, 50, 16, 8, 1},
        {"s411.jpg", TJSAMP_411, 0, 50, 16, 8, 1},
        {"progressive420.jpg", TJSAMP_420, TJFLAG_PROGRESSIVE, 60, 16, 8, 1},
        {"odd_size422.jpg", TJSAMP_422, 0, 60, 15, 7, 1},
    };
    for (unsigned i = 0; i < sizeof jobs / sizeof jobs[0]; ++i) {
        tjhandle t = tjInitCompress();
        unsigned char* out = NULL; unsigned long size = 0;
        if (tjCompress2(t, rgb, jobs[i].w, w * 3, jobs[i].h, TJPF_RGB, &out, &size, jobs[i].samp, jobs[i].quality, jobs[i].flags) != 0) {
            fprintf(stderr, "%s: %s\n", jobs[i].name, tjGetErrorStr2(t)); return 1;
        }
        write(jobs[i].name, out, size, jobs[i].full);
        if (i == 0) {
            write("truncated420.jpg", out, size / 2, 1);          /* no EOI: a cut USB transfer */
            unsigned char* pad = malloc(size + 8); memcpy(pad, out, size); memset(pad + size, 0, 8);
            write("padded420.jpg", pad, size + 8, 1);              /* EOI then zero padding */
            memcpy(pad, out, size); pad[size / 2] ^= 0x55;
            write("corrupt420.jpg", pad, size, 1);                 /* a flipped byte inside */
            free(pad);
        }
        tjFree(out); tjDestroy(t);
    }
    return 0;
}
