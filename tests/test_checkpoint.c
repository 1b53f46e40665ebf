/* tinyq tests — checkpoints: tq_crc32 equals zlib's crc32; an agent saved mid-run and loaded
 * into a fresh one continues bit for bit like the original (weights, Adam, RNG, replay);
 * a bad magic, another version, a truncated file, a flipped byte (CRC), a config mismatch and
 * a save during an episode are refused; a checkpoint of the version-1 format (before n_step)
 * still loads, as n_step 1, and n_step travels in version 2. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "tinyq/checkpoint.h"
#include "util/side_env.h"

static uint32_t zcrc(uint32_t crc, const uint8_t *p, size_t n)
{
    return (uint32_t)crc32(crc, p, (uInt)n);
}

static void test_crc_matches_zlib(void **state)
{
    (void)state;
    uint8_t buf[1000];
    for (int i = 0; i < 1000; i++)
        buf[i] = (uint8_t)(i * 7 + (i >> 3));
    assert_int_equal(tq_crc32(0, (const uint8_t *)"123456789", 9), 0xcbf43926u);
    assert_int_equal(tq_crc32(0, buf, sizeof buf), zcrc(0, buf, sizeof buf));
    assert_int_equal(tq_crc32(tq_crc32(0, buf, 300), buf + 300, 700), zcrc(0, buf, 1000));
}

static tq_dqn_config cfg(void)
{
    tq_dqn_config c = tq_dqn_default_config();
    c.batch = 4;
    c.replay_capacity = 40;
    c.learning_starts = 8;
    c.target_sync = 7;
    c.eps_decay_steps = 50;
    return c;
}

static void test_round_trip_continues_identically(void **state)
{
    (void)state;
    tq_dqn_config c = cfg();
    tq_dqn a, b;
    void *ma = tqt_dqn_new(&a, &c, 11), *mb = tqt_dqn_new(&b, &c, 999);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 12);
    tqt_dqn_episodes(&a, &env, 100, 4); /* 52 entries through a 40-entry ring */
    const uint8_t user[5] = {1, 2, 3, 4, 5};
    uint32_t size = tq_replay_size(&a.replay);
    uint64_t first = a.replay.total - size;
    size_t cap = tq_checkpoint_size(sizeof user, size);
    uint8_t *buf = malloc(cap);
    size_t written;
    assert_int_equal(tq_checkpoint_save(buf, &written, &a, user, sizeof user, first, size, zcrc,
                                        cap - 1),
                     TQ_ERR_SIZE);
    assert_int_equal(
        tq_checkpoint_save(buf, &written, &a, user, sizeof user, first, size, zcrc, cap), TQ_OK);
    assert_int_equal(written, cap);
    tq_checkpoint_info info;
    const char *what = NULL;
    assert_int_equal(tq_checkpoint_peek(&info, &what, buf, written, NULL), TQ_OK);
    assert_int_equal(info.user_bytes, 5);
    assert_memory_equal(info.user, user, 5);
    assert_int_equal(info.agent_steps, a.agent_steps);
    assert_int_equal(info.n_records, size);
    assert_int_equal(tq_checkpoint_load(&b, &what, buf, written, zcrc), TQ_OK);
    assert_memory_equal(a.online, b.online, (size_t)TQ_NET_N_PARAMS * 4);
    /* both continue: same episodes, same weights and Adam state after */
    tqt_side_env e2;
    tq_env env2;
    tqt_side_env_make(&env2, &e2, 12);
    e2.frames = e.frames; /* the corner pixel counts frames */
    tqt_dqn_episodes(&a, &env, 200, 3);
    tqt_dqn_episodes(&b, &env2, 200, 3);
    assert_true(a.grad_steps > 20 && a.grad_steps == b.grad_steps);
    assert_memory_equal(a.online, b.online, (size_t)TQ_NET_N_PARAMS * 4);
    assert_memory_equal(a.target, b.target, (size_t)TQ_NET_N_PARAMS * 4);
    assert_memory_equal(a.adam_m, b.adam_m, (size_t)TQ_NET_N_PARAMS * 4);
    assert_true(a.rng.state == b.rng.state);

    /* ---- refusals ---- */
    uint8_t *bad = malloc(written);
    memcpy(bad, buf, written);
    bad[0] = 'X';
    assert_int_equal(tq_checkpoint_peek(&info, &what, bad, written, zcrc), TQ_ERR_FORMAT);
    assert_non_null(strstr(what, "magic"));
    memcpy(bad, buf, written);
    bad[8] = TQ_CHECKPOINT_VERSION + 1; /* a version to come, CRC made valid again */
    uint32_t crc = zcrc(0, bad, written - 4);
    for (int k = 0; k < 4; k++)
        bad[written - 4 + (size_t)k] = (uint8_t)(crc >> (8 * k));
    assert_int_equal(tq_checkpoint_peek(&info, &what, bad, written, zcrc), TQ_ERR_UNSUPPORTED);
    assert_non_null(strstr(what, "version"));
    memcpy(bad, buf, written);
    assert_int_equal(tq_checkpoint_peek(&info, &what, bad, written - 100, zcrc), TQ_ERR_FORMAT);
    assert_non_null(strstr(what, "truncated"));
    bad[written / 2] ^= 0x10;
    assert_int_equal(tq_checkpoint_peek(&info, &what, bad, written, zcrc), TQ_ERR_FORMAT);
    assert_non_null(strstr(what, "CRC"));
    assert_int_equal(tq_checkpoint_peek(&info, &what, bad, 10, zcrc), TQ_ERR_FORMAT);
    /* another config */
    tq_dqn_config c2 = c;
    c2.gamma = 0.9f;
    tq_dqn d;
    void *md = tqt_dqn_new(&d, &c2, 1);
    float w0 = d.online[0];
    assert_int_equal(tq_checkpoint_load(&d, &what, buf, written, zcrc), TQ_ERR_ARG);
    assert_non_null(strstr(what, "config"));
    assert_true(d.online[0] == w0); /* untouched */
    /* during an episode */
    assert_int_equal(tq_dqn_episode_begin(&a, &env, 1, 1), TQ_OK);
    assert_int_equal(
        tq_checkpoint_save(buf, &written, &a, NULL, 0, first, 0, zcrc, cap), TQ_ERR_STATE);
    free(bad);
    free(buf);
    free(ma);
    free(mb);
    free(md);
}

static void set_crc(uint8_t *b, size_t n)
{
    uint32_t crc = zcrc(0, b, n - 4);
    for (int k = 0; k < 4; k++)
        b[n - 4 + (size_t)k] = (uint8_t)(crc >> (8 * k));
}

/* the bytes of an older file from a version-3 one of an n_step 1 agent without terminal
 * early ends: version 2 without the u32 early_end_terminal after n_step, version 1 without
 * n_step either; version and body length set, CRC recomputed */
static size_t to_older(uint8_t *dst, const uint8_t *src, size_t n, int version)
{
    const size_t drop = version == 1 ? 8 : 4, at = TQ_CHECKPOINT_HEADER + 4 * 19 + 8 - drop;
    memcpy(dst, src, at);
    memcpy(dst + at, src + at + drop, n - at - drop);
    n -= drop;
    dst[8] = (uint8_t)version;
    uint64_t body = n - TQ_CHECKPOINT_HEADER - 4;
    for (int k = 0; k < 8; k++)
        dst[16 + k] = (uint8_t)(body >> (8 * k));
    set_crc(dst, n);
    return n;
}

static void test_versions_and_n_step(void **state)
{
    (void)state;
    tq_dqn_config c = cfg(), c3 = cfg();
    c3.n_step = 3;
    tq_dqn a, b, d;
    void *ma = tqt_dqn_new(&a, &c, 11), *mb = tqt_dqn_new(&b, &c, 5), *md = tqt_dqn_new(&d, &c3, 5);
    tqt_side_env e;
    tq_env env;
    tqt_side_env_make(&env, &e, 12);
    tqt_dqn_episodes(&a, &env, 30, 2);
    uint32_t size = tq_replay_size(&a.replay);
    size_t cap = tq_checkpoint_size(0, size), written;
    uint8_t *buf = malloc(cap), *old = malloc(cap);
    assert_int_equal(tq_checkpoint_save(buf, &written, &a, NULL, 0, a.replay.total - size, size,
                                        zcrc, cap),
                     TQ_OK);
    assert_int_equal(buf[8], TQ_CHECKPOINT_VERSION);
    tq_checkpoint_info info;
    const char *what = NULL;
    for (int v = 1; v <= 2; v++) { /* older versions load: n_step 1, truncating early ends */
        size_t n1 = to_older(old, buf, written, v);
        assert_int_equal(tq_checkpoint_peek(&info, &what, old, n1, zcrc), TQ_OK);
        assert_int_equal(info.version, v);
        assert_int_equal(info.cfg.n_step, 1);
        assert_int_equal(info.cfg.early_end_terminal, 0);
        memset(b.online, 0, (size_t)TQ_NET_N_PARAMS * 4);
        assert_int_equal(tq_checkpoint_load(&b, &what, old, n1, zcrc), TQ_OK);
        assert_memory_equal(a.online, b.online, (size_t)TQ_NET_N_PARAMS * 4);
        assert_int_equal(b.replay.total, a.replay.total);
    }
    /* early_end_terminal travels in version 3, and must match the agent's */
    assert_int_equal(tq_dqn_set_early_end_terminal(&a, 1), TQ_OK);
    assert_int_equal(tq_checkpoint_save(buf, &written, &a, NULL, 0, a.replay.total - size, size,
                                        zcrc, cap),
                     TQ_OK);
    assert_int_equal(tq_checkpoint_peek(&info, &what, buf, written, zcrc), TQ_OK);
    assert_int_equal(info.cfg.early_end_terminal, 1);
    assert_int_equal(tq_checkpoint_load(&b, &what, buf, written, zcrc), TQ_ERR_ARG);
    assert_non_null(strstr(what, "config"));
    assert_int_equal(tq_dqn_set_early_end_terminal(&b, 1), TQ_OK);
    assert_int_equal(tq_checkpoint_load(&b, &what, buf, written, zcrc), TQ_OK);
    const size_t at_eet = TQ_CHECKPOINT_HEADER + 4 * 19 + 4;
    buf[at_eet] = 2; /* neither 0 nor 1 */
    set_crc(buf, written);
    assert_int_equal(tq_checkpoint_peek(&info, &what, buf, written, zcrc), TQ_ERR_FORMAT);
    assert_non_null(strstr(what, "config out of range"));
    buf[at_eet] = 0;
    buf[at_eet + 3] = 1; /* 2^24: not a 1 either */
    set_crc(buf, written);
    assert_int_equal(tq_checkpoint_peek(&info, &what, buf, written, zcrc), TQ_ERR_FORMAT);
    assert_int_equal(tq_dqn_set_early_end_terminal(&a, 0), TQ_OK);
    assert_int_equal(tq_checkpoint_save(buf, &written, &a, NULL, 0, a.replay.total - size, size,
                                        zcrc, cap),
                     TQ_OK);
    /* an n_step 1 checkpoint is not an n_step 3 agent's */
    assert_int_equal(tq_checkpoint_load(&d, &what, buf, written, zcrc), TQ_ERR_ARG);
    assert_non_null(strstr(what, "config"));
    /* n_step 3 round-trips in version 3 */
    tqt_dqn_episodes(&d, &env, 30, 2);
    size = tq_replay_size(&d.replay);
    assert_int_equal(tq_checkpoint_save(buf, &written, &d, NULL, 0, d.replay.total - size, size,
                                        zcrc, cap),
                     TQ_OK);
    assert_int_equal(tq_checkpoint_peek(&info, &what, buf, written, zcrc), TQ_OK);
    assert_int_equal(info.cfg.n_step, 3);
    /* an n_step out of range is a config out of range */
    const size_t at = TQ_CHECKPOINT_HEADER + 4 * 19;
    buf[at] = 0;
    set_crc(buf, written);
    assert_int_equal(tq_checkpoint_peek(&info, &what, buf, written, zcrc), TQ_ERR_FORMAT);
    assert_non_null(strstr(what, "config out of range"));
    buf[at] = TQ_REPLAY_MAX_NSTEP + 1;
    set_crc(buf, written);
    assert_int_equal(tq_checkpoint_peek(&info, &what, buf, written, zcrc), TQ_ERR_FORMAT);
    free(buf);
    free(old);
    free(ma);
    free(mb);
    free(md);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_matches_zlib),
        cmocka_unit_test(test_round_trip_continues_identically),
        cmocka_unit_test(test_versions_and_n_step),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
