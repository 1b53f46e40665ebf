/* tinyq tests — replay: frames stored once, stacks rebuilt from indices never mixing
 * episodes (first frame repeated at the start), termination stored as done and truncation
 * not, the ring overwriting its oldest entries, uniform sampling, records round trip, errors. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tinyq/replay.h"

#define CAP 64

static uint8_t mem[CAP * TQ_REPLAY_BYTES_PER_ENTRY] __attribute__((aligned(8)));

/* frame k of episode e: byte 0 = e, byte 1 = k, the rest e ^ k */
static void make_frame(uint8_t *f, int e, int k)
{
    memset(f, (e ^ k) & 0xff, TQ_PP_FRAME);
    f[0] = (uint8_t)e;
    f[1] = (uint8_t)k;
}

/* Records episodes of the given lengths (steps); episode e terminates if term[e], else it
 * is truncated. Action of step k = k % 5, reward = e + k / 100. */
static void record(tq_replay *rb, const int *len, const int *term, int n_ep)
{
    uint8_t f[TQ_PP_FRAME];
    for (int e = 0; e < n_ep; e++) {
        make_frame(f, e, 0);
        assert_int_equal(tq_replay_begin_episode(rb, f), TQ_OK);
        for (int k = 0; k < len[e]; k++) {
            make_frame(f, e, k + 1);
            int last = k == len[e] - 1;
            assert_int_equal(
                tq_replay_add(rb, k % 5, (float)e + (float)k / 100.0f, last && term[e], f),
                TQ_OK);
        }
    }
}

/* x holds a stack of frames of episode e at steps want[0..3] */
static void check_stack_f32(const float *x, int e, const int *want)
{
    for (int j = 0; j < 4; j++) {
        const float *f = x + (size_t)j * TQ_PP_FRAME;
        assert_true(f[0] == (float)e / 255.0f);
        assert_true(f[1] == (float)want[j] / 255.0f);
        assert_true(f[100] == (float)((e ^ want[j]) & 0xff) / 255.0f);
    }
}

static void test_layout_and_errors(void **state)
{
    (void)state;
    assert_int_equal(tq_replay_mem_size(100000), (size_t)706300000);
    tq_replay rb;
    assert_int_equal(tq_replay_init(&rb, mem, sizeof mem, 7), TQ_ERR_ARG);
    assert_int_equal(tq_replay_init(&rb, mem, sizeof mem - 1, CAP), TQ_ERR_SIZE);
    assert_int_equal(tq_replay_init(&rb, mem + 1, sizeof mem - 1, 8), TQ_ERR_ARG);
    assert_int_equal(tq_replay_init(&rb, mem, sizeof mem, CAP), TQ_OK);
    uint8_t f[TQ_PP_FRAME] = {0};
    assert_int_equal(tq_replay_add(&rb, 0, 0, 0, f), TQ_ERR_STATE); /* no episode */
    static float s[2 * 4 * TQ_PP_FRAME], s2[2 * 4 * TQ_PP_FRAME];
    uint8_t a[2], d[2];
    float r[2];
    tq_rng rng;
    tq_rng_seed(&rng, 1, 1);
    assert_int_equal(tq_replay_sample_f32(s, s2, a, r, d, NULL, &rb, &rng, 1), TQ_ERR_STATE);
    assert_int_equal(tq_replay_begin_episode(&rb, f), TQ_OK);
    assert_int_equal(tq_replay_add(&rb, 255, 0, 0, f), TQ_ERR_ARG);
    assert_int_equal(tq_replay_add(&rb, -1, 0, 0, f), TQ_ERR_ARG);
    /* one frame only: nothing to sample yet */
    assert_int_equal(tq_replay_sample_f32(s, s2, a, r, d, NULL, &rb, &rng, 1), TQ_ERR_STATE);
    assert_int_equal(tq_replay_add(&rb, 3, 1.5f, 1, f), TQ_OK);
    assert_int_equal(tq_replay_add(&rb, 3, 1.5f, 0, f), TQ_ERR_STATE); /* terminated */
    assert_int_equal(tq_replay_sample_f32(s, s2, a, r, d, NULL, &rb, &rng, 2), TQ_OK);
    assert_int_equal(a[0], 3);
    assert_int_equal(d[0], 1);
    assert_true(r[1] == 1.5f);
    assert_int_equal(tq_replay_sample_f32(s, s2, a, r, d, NULL, &rb, &rng, 0), TQ_ERR_ARG);
}

/* every transition of the ring, by index: stacks, next stacks, flags */
static void test_stacks_and_flags(void **state)
{
    (void)state;
    tq_replay rb;
    assert_int_equal(tq_replay_init(&rb, mem, sizeof mem, CAP), TQ_OK);
    const int len[3] = {6, 2, 5}, term[3] = {1, 0, 0};
    record(&rb, len, term, 3);
    assert_int_equal(tq_replay_size(&rb), 6 + 1 + 2 + 1 + 5 + 1);
    uint64_t i = 0;
    for (int e = 0; e < 3; e++) {
        for (int k = 0; k <= len[e]; k++, i++) {
            const uint8_t *f[4];
            assert_int_equal(tq_replay_stack(f, &rb, i), TQ_OK);
            for (int j = 0; j < 4; j++) {
                int want = k - (3 - j) < 0 ? 0 : k - (3 - j); /* first frame repeated */
                assert_int_equal(f[j][0], e);
                assert_int_equal(f[j][1], want);
            }
            /* the last frame of an episode is never a transition's s */
            assert_int_equal(tq_replay_valid(&rb, i), k < len[e]);
            if (k < len[e]) {
                size_t sl = (size_t)(i % CAP);
                assert_int_equal(rb.action[sl], k % 5);
                /* only the terminating step of episode 0 is done; truncation bootstraps */
                assert_int_equal(rb.done[sl], e == 0 && k == len[e] - 1);
            }
        }
    }
}

/* sampled transitions: s and s' from one episode, s' = s shifted by one frame, and the
 * draw uniform over the valid transitions */
static void test_sampling(void **state)
{
    (void)state;
    tq_replay rb;
    assert_int_equal(tq_replay_init(&rb, mem, sizeof mem, CAP), TQ_OK);
    /* 100 entries through a 64-entry ring: the oldest are overwritten */
    const int len[7] = {20, 3, 17, 9, 11, 25, 8}, term[7] = {1, 0, 1, 0, 0, 1, 0};
    record(&rb, len, term, 7);
    assert_int_equal(tq_replay_size(&rb), CAP);
    uint64_t first = rb.total - CAP;
    int n_valid = 0;
    static int counts[200];
    for (uint64_t i = first; i < rb.total; i++)
        n_valid += tq_replay_valid(&rb, i);
    tq_rng rng;
    tq_rng_seed(&rng, 42, 7);
    enum { B = 32, ROUNDS = 400 };
    static float s[B * 4 * TQ_PP_FRAME], s2[B * 4 * TQ_PP_FRAME];
    uint8_t a[B], d[B];
    float r[B];
    uint64_t idx[B];
    for (int round = 0; round < ROUNDS; round++) {
        assert_int_equal(tq_replay_sample_f32(s, s2, a, r, d, idx, &rb, &rng, B), TQ_OK);
        for (int b = 0; b < B; b++) {
            assert_true(tq_replay_valid(&rb, idx[b]));
            assert_true(idx[b] >= first && idx[b] + 1 < rb.total);
            counts[idx[b] - first]++;
            const float *x = s + (size_t)b * 4 * TQ_PP_FRAME;
            const float *x2 = s2 + (size_t)b * 4 * TQ_PP_FRAME;
            int e = (int)(x[0] * 255.0f + 0.5f), k = (int)(x[3 * TQ_PP_FRAME + 1] * 255.0f + 0.5f);
            int want[4], want2[4];
            for (int j = 0; j < 4; j++) {
                want[j] = k - (3 - j) < 0 ? 0 : k - (3 - j);
                want2[j] = k + 1 - (3 - j) < 0 ? 0 : k + 1 - (3 - j);
            }
            check_stack_f32(x, e, want);
            check_stack_f32(x2, e, want2);
            assert_true(k < len[e]);
            assert_int_equal(a[b], k % 5);
            assert_true(r[b] == (float)e + (float)k / 100.0f);
            assert_int_equal(d[b], term[e] && k == len[e] - 1);
        }
    }
    /* the draws alone, then the rows filled in two pieces (the two-thread learn step): the
     * indices and every row of sample_f32 with an rng in the same state */
    {
        static float t[B * 4 * TQ_PP_FRAME], t2[B * 4 * TQ_PP_FRAME];
        uint8_t a2[B], d2[B];
        float r2[B];
        uint64_t idx2[B];
        tq_rng g1 = rng, g2 = rng;
        assert_int_equal(tq_replay_sample_f32(s, s2, a, r, d, idx, &rb, &g1, B), TQ_OK);
        assert_int_equal(tq_replay_sample_idx(idx2, &rb, &g2, B), TQ_OK);
        assert_memory_equal(idx, idx2, sizeof idx);
        tq_replay_fill_f32(t, t2, a2, r2, d2, idx2, B / 2, B, &rb);
        tq_replay_fill_f32(t, t2, a2, r2, d2, idx2, 0, B / 2, &rb);
        assert_memory_equal(s, t, sizeof s);
        assert_memory_equal(s2, t2, sizeof s2);
        assert_memory_equal(a, a2, sizeof a);
        assert_memory_equal(r, r2, sizeof r);
        assert_memory_equal(d, d2, sizeof d);
    }
    /* uniform: each valid transition expected ROUNDS*B/n_valid times; all within 40 % */
    double expect = (double)ROUNDS * B / n_valid;
    for (uint64_t i = first; i < rb.total; i++) {
        int c = counts[i - first];
        if (tq_replay_valid(&rb, i)) {
            assert_true(c > 0.6 * expect && c < 1.4 * expect);
        } else {
            assert_int_equal(c, 0);
        }
    }
    /* the overwritten part: an entry whose stack reaches before the oldest stored frame is
     * not valid (episode 3 frames 1..3 when the ring starts mid-episode) */
    int stale = 0;
    for (uint64_t i = first; i < first + 3; i++)
        stale += !tq_replay_valid(&rb, i);
    assert_true(stale > 0);
}

static void test_records(void **state)
{
    (void)state;
    static uint8_t mem2[CAP * TQ_REPLAY_BYTES_PER_ENTRY] __attribute__((aligned(8)));
    tq_replay rb, rb2;
    assert_int_equal(tq_replay_init(&rb, mem, sizeof mem, CAP), TQ_OK);
    assert_int_equal(tq_replay_init(&rb2, mem2, sizeof mem2, CAP), TQ_OK);
    const int len[4] = {30, 12, 40, 9}, term[4] = {0, 1, 0, 1};
    record(&rb, len, term, 4);
    uint8_t rec[TQ_REPLAY_RECORD_BYTES];
    for (uint64_t i = rb.total - CAP; i < rb.total; i++) {
        assert_int_equal(tq_replay_get_record(rec, &rb, i), TQ_OK);
        assert_int_equal(tq_replay_put_record(&rb2, i, rec), TQ_OK);
    }
    assert_int_equal(tq_replay_get_record(rec, &rb, rb.total), TQ_ERR_ARG);
    assert_int_equal(tq_replay_get_record(rec, &rb, rb.total - CAP - 1), TQ_ERR_ARG);
    assert_int_equal(tq_replay_set_count(&rb2, rb.total, rb.open), TQ_OK);
    assert_memory_equal(mem, mem2, sizeof mem);
    tq_rng g1, g2;
    tq_rng_seed(&g1, 5, 5);
    tq_rng_seed(&g2, 5, 5);
    static float s[4 * TQ_PP_FRAME], s2[4 * TQ_PP_FRAME], t[4 * TQ_PP_FRAME], t2[4 * TQ_PP_FRAME];
    uint8_t a, d, a2, d2;
    float r, r2;
    assert_int_equal(tq_replay_sample_f32(s, s2, &a, &r, &d, NULL, &rb, &g1, 1), TQ_OK);
    assert_int_equal(tq_replay_sample_f32(t, t2, &a2, &r2, &d2, NULL, &rb2, &g2, 1), TQ_OK);
    assert_memory_equal(s, t, sizeof s);
    rec[TQ_PP_FRAME + 2] = 4; /* distance out of range */
    assert_int_equal(tq_replay_put_record(&rb2, 0, rec), TQ_ERR_FORMAT);
}

/* n-step windows over every transition of a ring that has wrapped, against the episodes as
 * recorded: window m = min(n, steps left in the episode), done only where it reaches a
 * termination, reward sum_j gamma^j r, s' the stack m frames on; n = 1 the one-step fill */
static void test_nstep_windows(void **state)
{
    (void)state;
    tq_replay rb;
    assert_int_equal(tq_replay_init(&rb, mem, sizeof mem, CAP), TQ_OK);
    const int len[7] = {20, 3, 17, 9, 11, 25, 8}, term[7] = {1, 0, 1, 0, 0, 1, 0};
    record(&rb, len, term, 7);
    const float gamma = 0.9f;
    static float s[2][4 * TQ_PP_FRAME], s2[2][4 * TQ_PP_FRAME];
    const int ns[3] = {1, 3, TQ_REPLAY_MAX_NSTEP};
    int checked = 0, short_done = 0, short_trunc = 0;
    for (int t = 0; t < 3; t++) {
        const int n = ns[t];
        uint64_t i = 0;
        for (int e = 0; e < 7; e++) {
            for (int k = 0; k <= len[e]; k++, i++) {
                if (!tq_replay_valid(&rb, i))
                    continue;
                uint8_t act[2], done[2], steps[2];
                float rew[2];
                tq_replay_fill_nstep_f32(s[0], s2[0], act, rew, done, steps, &i, 0, 1, &rb, n,
                                         gamma);
                int left = len[e] - k, m = n < left ? n : left;
                assert_int_equal(steps[0], m);
                assert_int_equal(act[0], k % 5);
                assert_int_equal(done[0], term[e] && m == left);
                double want = 0.0, g = 1.0;
                for (int j = 0; j < m; j++, g *= gamma)
                    want += g * ((double)e + (double)(float)((float)(k + j) / 100.0f));
                assert_true(fabs(rew[0] - want) <= 1e-5 * (1.0 + fabs(want)));
                int ws[4], wn[4];
                for (int j = 0; j < 4; j++) {
                    ws[j] = k - (3 - j) < 0 ? 0 : k - (3 - j);
                    wn[j] = k + m - (3 - j) < 0 ? 0 : k + m - (3 - j);
                }
                check_stack_f32(s[0], e, ws);
                check_stack_f32(s2[0], e, wn);
                if (n == 1) { /* the same bits as the one-step fill */
                    tq_replay_fill_f32(s[1], s2[1], act + 1, rew + 1, done + 1, &i, 0, 1, &rb);
                    assert_memory_equal(s[0], s[1], sizeof s[0]);
                    assert_memory_equal(s2[0], s2[1], sizeof s2[0]);
                    assert_true(rew[0] == rew[1] && done[0] == done[1] && act[0] == act[1]);
                }
                short_done += n > 1 && m < n && done[0];
                short_trunc += n > 1 && m < n && !done[0];
                checked++;
            }
        }
    }
    /* the wrapped ring left transitions of the last five episodes, shortened windows of both
     * kinds among them */
    assert_true(checked > 3 * 50 && short_done > 0 && short_trunc > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_layout_and_errors),
        cmocka_unit_test(test_stacks_and_flags),
        cmocka_unit_test(test_sampling),
        cmocka_unit_test(test_nstep_windows),
        cmocka_unit_test(test_records),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
