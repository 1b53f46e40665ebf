/* tinyq tests — comparing RGB frames. */
#include "pixels.h"

#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>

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

long tqt_far_pixels(const uint8_t *a, const uint8_t *b, int w, int r0, int r1, int levels)
{
    long n = 0;
    for (int y = r0; y < r1; y++)
        for (int x = 0; x < w; x++) {
            const size_t i = ((size_t)y * (size_t)w + (size_t)x) * 3;
            int far = 0;
            for (int c = 0; c < 3; c++) {
                int d = (int)a[i + c] - (int)b[i + c];
                far |= d > levels || d < -levels;
            }
            n += far;
        }
    return n;
}

const char *const tqt_obj_name[TQT_OBJ_N] = {"none",     "background", "grass stripe",
                                             "road",     "red kerb",   "white kerb",
                                             "hull",     "wheel"};

static int near(const uint8_t *p, int r, int g, int b)
{
    const int tol = 3;
    return abs(p[0] - r) <= tol && abs(p[1] - g) <= tol && abs(p[2] - b) <= tol;
}

static int obj_class(const uint8_t *p, int in_car)
{
    if (near(p, 100, 202, 100))
        return TQT_OBJ_BG;
    if (near(p, 100, 228, 100))
        return TQT_OBJ_GRASS;
    /* road shades 102, 104.55, 107.1 (and 102 once visited) drawn truncated, minus 2 */
    if (p[0] >= 97 && p[0] <= 108 && abs(p[1] - p[0]) <= 1 && abs(p[2] - p[0]) <= 1)
        return TQT_OBJ_ROAD;
    if (near(p, 253, 0, 0))
        return TQT_OBJ_KERB_RED;
    if (near(p, 253, 253, 253))
        return TQT_OBJ_KERB_WHITE;
    if (near(p, 202, 0, 0))
        return TQT_OBJ_HULL;
    /* a wheel is under 1 x 2 observation pixels: its darkest pixels are grey, not black */
    if (in_car && p[0] < 60 && abs(p[1] - p[0]) <= 3 && abs(p[2] - p[0]) <= 3)
        return TQT_OBJ_WHEEL;
    return TQT_OBJ_NONE;
}

void tqt_obj_count(tqt_obj_counts *c, const uint8_t *ours, const uint8_t *ref, int w, int r0,
                   int r1, const int car[4])
{
    for (int y = r0; y < r1; y++)
        for (int x = 0; x < w; x++) {
            const size_t i = ((size_t)y * (size_t)w + (size_t)x) * 3;
            int in_car = car != NULL && x >= car[0] && y >= car[1] && x < car[2] && y < car[3];
            int kr = obj_class(ref + i, in_car), ko = obj_class(ours + i, in_car);
            c->ref[kr]++;
            c->ours[ko]++;
            if (kr == ko) {
                c->found[kr]++;
                c->right[ko]++;
            }
        }
}

int tqt_obj_check(const tqt_obj_counts *c, const char *what, const long min_ref[TQT_OBJ_N],
                  double min_found, char *msg, size_t cap)
{
    int bad = 0;
    for (int k = TQT_OBJ_NONE + 1; k < TQT_OBJ_N; k++) {
        double found = c->ref[k] ? (double)c->found[k] / (double)c->ref[k] : 0.0;
        double right = c->ours[k] ? (double)c->right[k] / (double)c->ours[k] : 0.0;
        printf("%s %-12s: reference %6ld px, %.3f found | ours %6ld px, %.3f right\n", what,
               tqt_obj_name[k], c->ref[k], found, c->ours[k], right);
        if (bad)
            continue;
        if (c->ref[k] < min_ref[k]) {
            snprintf(msg, cap, "%s: the reference frames hold only %ld %s pixels (need %ld)",
                     what, c->ref[k], tqt_obj_name[k], min_ref[k]);
            bad = 1;
        } else if (found < min_found || right < min_found) {
            snprintf(msg, cap, "%s %s: %.3f of the reference's pixels found, %.3f of ours right "
                     "(bound %.2f)", what, tqt_obj_name[k], found, right, min_found);
            bad = 1;
        }
    }
    return bad;
}
