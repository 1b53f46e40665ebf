/* tinyq simulator — box-filtering a GL sample buffer into the picture. */
#include "render_internal.h"

#include <string.h>

void tq_rnd_downsample(const uint8_t *fb, int fw, int fh, int ss, uint8_t *rgb, int w, int rows,
                       int bias)
{
    const unsigned n = (unsigned)(ss * ss);
    for (int y = 0; y < rows; y++) {
        unsigned acc[TQ_VIEW_W][3];
        memset(acc, 0, sizeof(unsigned) * 3 * (size_t)w);
        for (int k = 0; k < ss; k++) {
            const uint8_t *src = fb + (size_t)(fh - 1 - (y * ss + k)) * (size_t)fw * 4;
            for (int x = 0; x < w; x++)
                for (int j = 0; j < ss; j++) {
                    const uint8_t *p = src + 4 * (x * ss + j);
                    acc[x][0] += p[0];
                    acc[x][1] += p[1];
                    acc[x][2] += p[2];
                }
        }
        uint8_t *dst = rgb + (size_t)y * (size_t)w * 3;
        for (int x = 0; x < w; x++)
            for (int c = 0; c < 3; c++) {
                /* ceil(mean) - 2: flat areas lose smoothscale's 2 levels */
                int v = (int)((acc[x][c] + n - 1) / n) - bias;
                dst[3 * x + c] = (uint8_t)(v < 0 ? 0 : v);
            }
    }
}

