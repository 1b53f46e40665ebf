/* tinyq tests — checkpoints: tq_crc32 equals zlib's crc32; an agent saved mid-run and loaded
 * into a fresh one continues bit for bit like the original (weights, Adam, RNG, replay);
 * a bad magic, another version, a truncated file, a flipped byte (CRC), a config mismatch and
 * a save during an episode are refused. */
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
    bad[8] = 2; /* version 2, CRC made valid again */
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_matches_zlib),
        cmocka_unit_test(test_round_trip_continues_identically),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
