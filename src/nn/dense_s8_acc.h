/* tinyq — the int8 dense layer's accumulation y[o] = kbias[o] + w[o] . x, o in [0, out),
 * written once for the two input types: dense_s8.c includes this file once for each, with
 *   DENSE_ACC_NAME                    the function's name
 *   DENSE_ACC_XT                      the input's element type (int8_t or int16_t)
 *   DENSE_ACC_ASM_X                   the written-out fc1 loop's 4-tap input step
 *                                     (TQ_S8_ASM_X8 or TQ_S8_ASM_X16, DSP targets)
 *   DENSE_ACC_PAIRS(x, t, x02, x13)   4 input taps at t as the int16 pairs (x0, x2), (x1, x3)
 *                                     that meet SXTB16 of the weights (DSP targets)
 *   DENSE_ACC_X1(x, t)                one input tap as int32
 *   DENSE_ACC_ROW(s, x, wr, in)       s + wr . x for one row (the rows left after the fours)
 * Four output rows per pass share each input word (DSP targets); exact int32 sums under the
 * bound of s8.h, so every path gives the same bits. The macros are undefined at the end. */

static void DENSE_ACC_NAME(int32_t *y, const DENSE_ACC_XT *x, const int8_t *w,
                           const int32_t *kbias, int in, int out)
{
    int o = 0;
#if TQ_S8_DSP
    for (; o + 4 <= out; o += 4) {
        const int8_t *w0 = w + (size_t)o * (size_t)in, *w1 = w0 + in, *w2 = w1 + in,
                     *w3 = w2 + in;
        int32_t s0 = kbias[o], s1 = kbias[o + 1], s2 = kbias[o + 2], s3 = kbias[o + 3];
        int t = 0;
#if defined(__GNUC__) && defined(__thumb2__)
        if (in == 2592) {
            const DENSE_ACC_XT *px = x, *end = x + 2592;
            TQ_S8_ASM_FC_LOOP(DENSE_ACC_ASM_X);
            t = 2592;
        }
#endif
        for (; t + 4 <= in; t += 4) {
            uint32_t p02, p13;
            DENSE_ACC_PAIRS(x, t, p02, p13);
            TQ_S8_4ROWS(p02, p13, t);
        }
        for (; t < in; t++) {
            int32_t xv = DENSE_ACC_X1(x, t);
            s0 += xv * w0[t];
            s1 += xv * w1[t];
            s2 += xv * w2[t];
            s3 += xv * w3[t];
        }
        y[o] = s0, y[o + 1] = s1, y[o + 2] = s2, y[o + 3] = s3;
    }
#endif
    for (; o < out; o++)
        y[o] = DENSE_ACC_ROW(kbias[o], x, w + (size_t)o * (size_t)in, in);
}

#undef DENSE_ACC_NAME
#undef DENSE_ACC_XT
#undef DENSE_ACC_ASM_X
#undef DENSE_ACC_PAIRS
#undef DENSE_ACC_X1
#undef DENSE_ACC_ROW
