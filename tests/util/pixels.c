/* tinyq tests — comparing RGB frames. */
#include "pixels.h"

#include <stddef.h>

void tqt_mad_rows(double out[3], const uint8_t *a, const uint8_t *b, int w, int r0, int r1)
{
    double s[3] = {0, 0, 0};
    for (int y = r0; y < r1; y++)
        for (int x = 0; x < w; x++)
            for (int c = 0; c < 3; c++) {
                size_t i = ((size_t)y * (size_t)w + (size_t)x) * 3 + (size_t)c;
                s[c] += a[i] > b[i] ? a[i] - b[i] : b[i] - a[i];
            }
    for (int c = 0; c < 3; c++)
        out[c] = s[c] / ((double)(r1 - r0) * w);
}
