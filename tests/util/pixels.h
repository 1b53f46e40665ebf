/* tinyq tests — comparing RGB frames. */
#ifndef TINYQ_TESTS_PIXELS_H
#define TINYQ_TESTS_PIXELS_H

#include <stdint.h>

/* Mean absolute difference per channel over rows [r0, r1) of two packed RGB frames of
 * width w (row 0 at the top): out[c] in levels. */
void tqt_mad_rows(double out[3], const uint8_t *a, const uint8_t *b, int w, int r0, int r1);

#endif /* TINYQ_TESTS_PIXELS_H */
