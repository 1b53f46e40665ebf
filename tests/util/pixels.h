/* tinyq tests — comparing RGB frames. */
#ifndef TINYQ_TESTS_PIXELS_H
#define TINYQ_TESTS_PIXELS_H

#include <stddef.h>
#include <stdint.h>

/* Mean absolute difference per channel over rows [r0, r1) of two packed RGB frames of
 * width w (row 0 at the top): out[c] in levels. */
void tqt_mad_rows(double out[3], const uint8_t *a, const uint8_t *b, int w, int r0, int r1);

/* Pixels of rows [r0, r1) where some channel of a and b differs by more than `levels`. A mean
 * hides a missing object; this count does not (a frame of the conformance runs has a few). */
long tqt_far_pixels(const uint8_t *a, const uint8_t *b, int w, int r0, int r1, int levels);

/* Kinds of object, recognised by colour in Gymnasium's drawing as it comes out of the
 * observation or view (drawn colour minus smoothscale's loss, 1-2 levels; within 3): the flat
 * inside of an object, not its anti-aliased edge. Wheels are black, which is also the colour
 * outside the playfield square, so they are only recognised inside a window around the car,
 * as any dark grey (a wheel covers under 1 x 2 observation pixels). */
enum {
    TQT_OBJ_NONE,
    TQT_OBJ_BG,         /* background square (102, 204, 102) */
    TQT_OBJ_GRASS,      /* grass stripes (102, 230, 102) */
    TQT_OBJ_ROAD,       /* road tiles, grey 102..107 */
    TQT_OBJ_KERB_RED,   /* kerb (255, 0, 0) */
    TQT_OBJ_KERB_WHITE, /* kerb (255, 255, 255) */
    TQT_OBJ_HULL,       /* car hull (204, 0, 0) */
    TQT_OBJ_WHEEL,      /* wheels (0, 0, 0): grey under 60, inside the car window only */
    TQT_OBJ_N
};
extern const char *const tqt_obj_name[TQT_OBJ_N];

/* Per kind: pixels of that kind in the reference (ref), and how many of them are of the same
 * kind in ours (found); pixels of the kind in ours (ours), and how many of them are in the
 * reference too (right). Accumulates over calls. */
typedef struct tqt_obj_counts {
    long ref[TQT_OBJ_N], found[TQT_OBJ_N], ours[TQT_OBJ_N], right[TQT_OBJ_N];
} tqt_obj_counts;

/* Classifies rows [r0, r1) of both w-wide frames; car = {x0, y0, x1, y1} (half-open) is the
 * window where black counts as a wheel, or NULL for none. */
void tqt_obj_count(tqt_obj_counts *c, const uint8_t *ours, const uint8_t *ref, int w, int r0,
                   int r1, const int car[4]);

/* Prints one line per kind (what, pixels and shares) and checks that the reference holds at
 * least min_ref[k] pixels of each kind k (the check sees the object at all) and that the
 * found and right shares are at least min_found. Returns 0, or 1 with the first failure
 * described in msg. */
int tqt_obj_check(const tqt_obj_counts *c, const char *what, const long min_ref[TQT_OBJ_N],
                  double min_found, char *msg, size_t cap);

#endif /* TINYQ_TESTS_PIXELS_H */
