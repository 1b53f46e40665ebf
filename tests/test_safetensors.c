/* tinyq tests — safetensors: files written by PyTorch's safetensors.torch.save_file load
 * (tests/data/st_*, from tools/golden/gen_safetensors_fixture.py), tinyq's writer produces
 * the reference writer's bytes, round trips are bit-exact, and every kind of malformed file
 * is refused with the right code and message, leaving the destination untouched. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <zlib.h>

#include "tinyq/net.h"
#include "tinyq/rng.h"
#include "tinyq/safetensors.h"

/* ---- helpers ---------------------------------------------------------------------------- */

/* whole file (gunzipped when the name ends in .gz; gzread passes plain files through) */
static uint8_t *read_data(const char *name, size_t *size)
{
    char path[256];
    snprintf(path, sizeof path, "tests/data/%s", name);
    gzFile f = gzopen(path, "rb");
    if (!f)
        fail_msg("cannot open %s (run the tests from the repository root)", path);
    size_t cap = 1 << 16, n = 0;
    uint8_t *buf = malloc(cap);
    assert_non_null(buf);
    for (;;) {
        if (n == cap) {
            cap *= 2;
            buf = realloc(buf, cap);
            assert_non_null(buf);
        }
        int got = gzread(f, buf + n, (unsigned)(cap - n));
        assert_true(got >= 0);
        if (got == 0)
            break;
        n += (size_t)got;
    }
    gzclose(f);
    *size = n;
    return buf;
}

static float bits_to_float(uint32_t u)
{
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static uint32_t float_to_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    return u;
}

static void expect_message(const tq_st_error *e, const char *want)
{
    char msg[512];
    tq_st_error_message(msg, e, sizeof msg);
    if (!strstr(msg, want))
        fail_msg("message \"%s\" lacks \"%s\"", msg, want);
}

/* ---- the small generic fixture (same list and formulas as the generator) ------------------ */

#define SMALL_N 6
#define SMALL_FLOATS (6 + 3 + 1 + 8 + 1 + 4)
static const struct {
    const char *name;
    int ndim;
    uint64_t shape[3];
} small_list[SMALL_N] = {
    {"a.weight", 2, {2, 3, 0}}, {"b.bias", 1, {3, 0, 0}},   {"c.scalar", 0, {0, 0, 0}},
    {"d.cube", 3, {2, 2, 2}},   {"e\"q\n", 1, {1, 0, 0}}, {"f.\xc3\xbc", 1, {4, 0, 0}},
};

/* spec over one block; *count of each tensor in counts */
static void small_spec(tq_st_tensor *spec, float *dst, const float *src)
{
    size_t off = 0;
    for (int k = 0; k < SMALL_N; k++) {
        memset(&spec[k], 0, sizeof spec[k]);
        spec[k].name = small_list[k].name;
        spec[k].ndim = small_list[k].ndim;
        size_t count = 1;
        for (int d = 0; d < small_list[k].ndim; d++) {
            spec[k].shape[d] = small_list[k].shape[d];
            count *= small_list[k].shape[d];
        }
        spec[k].dst = dst ? dst + off : NULL;
        spec[k].src = src ? src + off : NULL;
        off += count;
    }
    assert_int_equal(off, SMALL_FLOATS);
}

/* (k*100 + i) * 0.25 - 3; d.cube starts with -0, the smallest subnormal, FLT_MAX, -FLT_MIN */
static void small_values(float *v)
{
    tq_st_tensor spec[SMALL_N];
    small_spec(spec, v, NULL);
    for (int k = 0; k < SMALL_N; k++) {
        size_t count = k + 1 < SMALL_N ? (size_t)(spec[k + 1].dst - spec[k].dst)
                                       : (size_t)(v + SMALL_FLOATS - spec[k].dst);
        for (size_t i = 0; i < count; i++)
            spec[k].dst[i] = (float)((double)(k * 100 + (int)i) * 0.25 - 3.0);
    }
    float *cube = spec[3].dst;
    cube[0] = bits_to_float(0x80000000u);
    cube[1] = bits_to_float(0x00000001u);
    cube[2] = bits_to_float(0x7f7fffffu);
    cube[3] = bits_to_float(0x80800000u);
}

static void check_small_fixture(const char *file)
{
    size_t size;
    uint8_t *buf = read_data(file, &size);
    float got[SMALL_FLOATS], want[SMALL_FLOATS];
    tq_st_tensor spec[SMALL_N];
    tq_st_span spans[SMALL_N];
    tq_st_error e;
    small_values(want);
    memset(got, 0xa5, sizeof got);
    small_spec(spec, got, NULL);
    tq_status st = tq_st_load(spans, &e, spec, buf, SMALL_N, size);
    if (st) {
        char msg[256];
        tq_st_error_message(msg, &e, sizeof msg);
        fail_msg("%s: %s", file, msg);
    }
    for (int i = 0; i < SMALL_FLOATS; i++)
        assert_int_equal(float_to_bits(got[i]), float_to_bits(want[i]));
    /* spans point at the tensors' bytes in the file */
    for (int k = 0; k < SMALL_N; k++) {
        assert_true(spans[k].found);
        assert_true(spans[k].offset + spans[k].nbytes <= size);
        assert_memory_equal(buf + spans[k].offset, spec[k].dst, spans[k].nbytes);
    }
    free(buf);
}

static void test_torch_small_fixture_loads(void **state)
{
    (void)state;
    check_small_fixture("st_small.safetensors");
}

static void test_torch_fixture_with_metadata_loads(void **state)
{
    (void)state;
    check_small_fixture("st_small_meta.safetensors");
}

/* the reference writer's bytes for the same tensors (names sorted, so the orders agree) */
static void test_writer_matches_reference_bytes(void **state)
{
    (void)state;
    size_t ref_size, size, written;
    uint8_t *ref = read_data("st_small.safetensors", &ref_size);
    float v[SMALL_FLOATS];
    tq_st_tensor spec[SMALL_N];
    small_values(v);
    small_spec(spec, NULL, v);
    assert_int_equal(tq_st_save_size(&size, NULL, spec, SMALL_N), TQ_OK);
    assert_int_equal(size, ref_size);
    uint8_t *out = malloc(size);
    assert_non_null(out);
    assert_int_equal(tq_st_save(out, &written, NULL, spec, size, SMALL_N), TQ_OK);
    assert_int_equal(written, size);
    assert_memory_equal(out, ref, size);
    /* one byte short is refused, not truncated */
    assert_int_equal(tq_st_save(out, &written, NULL, spec, size - 1, SMALL_N), TQ_ERR_SIZE);
    assert_int_equal(written, 0);
    free(out);
    free(ref);
}

/* the reference writer's bytes with __metadata__ (PyTorch's save_file puts it first; the
 * fixture's entries in the order note, format), and tq_st_meta_get on that file */
static void test_metadata_writer_and_reader(void **state)
{
    (void)state;
    size_t ref_size, size, written;
    uint8_t *ref = read_data("st_small_meta.safetensors", &ref_size);
    float v[SMALL_FLOATS];
    tq_st_tensor spec[SMALL_N];
    small_values(v);
    small_spec(spec, NULL, v);
    const tq_st_meta meta[2] = {{"note", "tinyq \"fixture\" \xc3\xbc\n"}, {"format", "pt"}};
    assert_int_equal(tq_st_save_meta_size(&size, NULL, spec, meta, SMALL_N, 2), TQ_OK);
    assert_int_equal(size, ref_size);
    uint8_t *out = malloc(size);
    assert_non_null(out);
    assert_int_equal(tq_st_save_meta(out, &written, NULL, spec, meta, size, SMALL_N, 2), TQ_OK);
    assert_memory_equal(out, ref, size);
    char val[64];
    int found = -1;
    assert_int_equal(tq_st_meta_get(val, &found, ref, "note", sizeof val, ref_size), TQ_OK);
    assert_int_equal(found, 1);
    assert_string_equal(val, "tinyq \"fixture\" \xc3\xbc\n");
    assert_int_equal(tq_st_meta_get(val, &found, ref, "format", sizeof val, ref_size), TQ_OK);
    assert_string_equal(val, "pt");
    assert_int_equal(tq_st_meta_get(val, &found, ref, "absent", sizeof val, ref_size), TQ_OK);
    assert_int_equal(found, 0);
    assert_string_equal(val, "");
    assert_int_equal(tq_st_meta_get(val, &found, ref, "note", 5, ref_size), TQ_ERR_SIZE);
    /* a file without metadata: not found */
    size_t plain_size;
    uint8_t *plain = read_data("st_small.safetensors", &plain_size);
    assert_int_equal(tq_st_meta_get(val, &found, plain, "format", sizeof val, plain_size), TQ_OK);
    assert_int_equal(found, 0);
    /* metadata after the tensors (another writer's order) is found too */
    const char *hdr = "{\"a\":{\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[0,4]},"
                      "\"__metadata__\":{\"k\":\"v1\", \"action_repeat\" : \"4\"}}";
    uint8_t file[256] = {0};
    size_t hl = strlen(hdr);
    file[0] = (uint8_t)hl;
    memcpy(file + 8, hdr, hl);
    assert_int_equal(tq_st_meta_get(val, &found, file, "action_repeat", sizeof val, 8 + hl + 4),
                     TQ_OK);
    assert_int_equal(found, 1);
    assert_string_equal(val, "4");
    /* invalid metadata is refused by the writer */
    const tq_st_meta dup[2] = {{"k", "1"}, {"k", "2"}};
    assert_int_equal(tq_st_save_meta_size(&size, NULL, spec, dup, SMALL_N, 2), TQ_ERR_ARG);
    const tq_st_meta empty_key[1] = {{"", "1"}};
    assert_int_equal(tq_st_save_meta_size(&size, NULL, spec, empty_key, SMALL_N, 1), TQ_ERR_ARG);
    /* the network with metadata loads with tq_st_net_load */
    float *params = calloc(TQ_NET_N_PARAMS, sizeof *params);
    float *back = calloc(TQ_NET_N_PARAMS, sizeof *back);
    params[7] = 1.5f;
    size_t nsize = tq_st_net_save_meta_size(meta, 2);
    assert_true(nsize > tq_st_net_save_size());
    uint8_t *nf = malloc(nsize);
    assert_int_equal(tq_st_net_save_meta(nf, &written, NULL, params, meta, nsize, 2), TQ_OK);
    assert_int_equal(tq_st_net_load(back, NULL, nf, nsize), TQ_OK);
    assert_true(back[7] == 1.5f);
    assert_int_equal(tq_st_meta_get(val, &found, nf, "format", sizeof val, nsize), TQ_OK);
    assert_string_equal(val, "pt");
    free(nf);
    free(params);
    free(back);
    free(plain);
    free(out);
    free(ref);
}

/* ---- the network ------------------------------------------------------------------------ */

/* zeros except elements 0, count/2, count-1 of tensor k: ((k+1)*1e6 + i), negative for odd i */
static void net_pattern(float *params)
{
    size_t n;
    const tq_net_tensor *t = tq_net_tensors(&n);
    memset(params, 0, TQ_NET_N_PARAMS * sizeof *params);
    for (size_t k = 0; k < n; k++) {
        size_t idx[3] = {0, t[k].count / 2, t[k].count - 1};
        for (int j = 0; j < 3; j++) {
            size_t i = idx[j];
            double v = (double)((k + 1) * 1000000 + i) * (i % 2 ? -1.0 : 1.0);
            params[t[k].offset + i] = (float)v;
        }
    }
}

static void test_torch_net_fixture_loads(void **state)
{
    (void)state;
    size_t size;
    uint8_t *buf = read_data("st_net_torch.safetensors.gz", &size);
    float *got = malloc(TQ_NET_N_PARAMS * sizeof *got);
    float *want = malloc(TQ_NET_N_PARAMS * sizeof *want);
    assert_non_null(got);
    assert_non_null(want);
    net_pattern(want);
    tq_st_error e;
    assert_int_equal(tq_st_net_load(got, &e, buf, size), TQ_OK);
    assert_memory_equal(got, want, TQ_NET_N_PARAMS * sizeof *got);
    free(buf);
    free(got);
    free(want);
}

/* tinyq writes block order; the fixture was built independently in Python and loaded back by
 * safetensors.torch.load_file in the generator */
static void test_net_writer_matches_block_fixture(void **state)
{
    (void)state;
    size_t ref_size, written;
    uint8_t *ref = read_data("st_net_block.safetensors.gz", &ref_size);
    float *p = malloc(TQ_NET_N_PARAMS * sizeof *p);
    assert_non_null(p);
    net_pattern(p);
    size_t size = tq_st_net_save_size();
    assert_int_equal(size, ref_size);
    uint8_t *out = malloc(size);
    assert_non_null(out);
    assert_int_equal(tq_st_net_save(out, &written, NULL, p, size), TQ_OK);
    assert_int_equal(written, size);
    assert_memory_equal(out, ref, size);
    free(out);
    free(p);
    free(ref);
}

static void test_net_round_trip_bit_exact(void **state)
{
    (void)state;
    float *a = malloc(TQ_NET_N_PARAMS * sizeof *a);
    float *b = malloc(TQ_NET_N_PARAMS * sizeof *b);
    assert_non_null(a);
    assert_non_null(b);
    tq_rng r;
    tq_rng_seed(&r, 12345, 1);
    for (size_t i = 0; i < TQ_NET_N_PARAMS; i++) {
        uint32_t u;
        do /* any finite bit pattern: signs, subnormals, -0 */
            u = tq_rng_u32(&r);
        while ((u & 0x7f800000u) == 0x7f800000u);
        a[i] = bits_to_float(u);
    }
    size_t size = tq_st_net_save_size(), written;
    uint8_t *buf = malloc(size);
    assert_non_null(buf);
    assert_int_equal(tq_st_net_save(buf, &written, NULL, a, size), TQ_OK);
    /* data section is the parameter block in little-endian order */
    size_t data = size - 4 * (size_t)TQ_NET_N_PARAMS;
    assert_int_equal(data % 8, 0);
    for (size_t i = 0; i < TQ_NET_N_PARAMS; i += 9973) {
        uint32_t u = float_to_bits(a[i]);
        const uint8_t *q = buf + data + 4 * i;
        assert_int_equal(q[0] | q[1] << 8 | q[2] << 16 | (uint32_t)q[3] << 24, u);
    }
    memset(b, 0, TQ_NET_N_PARAMS * sizeof *b);
    assert_int_equal(tq_st_net_load(b, NULL, buf, written), TQ_OK);
    assert_memory_equal(a, b, TQ_NET_N_PARAMS * sizeof *a);
    free(a);
    free(b);
    free(buf);
}

/* "tinyq infer: model.safetensors: tensor 'fc1.weight': shape [256, 2591] ..." */
static void test_net_shape_message(void **state)
{
    (void)state;
    size_t size;
    uint8_t *buf = read_data("st_net_torch.safetensors.gz", &size);
    const char *pat = "\"shape\":[256,2592]";
    uint8_t *hit = NULL;
    for (size_t i = 0; i + strlen(pat) < size && !hit; i++)
        if (memcmp(buf + i, pat, strlen(pat)) == 0)
            hit = buf + i;
    assert_non_null(hit);
    hit[strlen(pat) - 2] = '1'; /* 2592 -> 2591, same length */
    float *p = malloc(TQ_NET_N_PARAMS * sizeof *p);
    assert_non_null(p);
    tq_st_error e;
    assert_int_equal(tq_st_net_load(p, &e, buf, size), TQ_ERR_FORMAT);
    assert_int_equal(e.code, TQ_ST_E_SHAPE);
    char msg[256];
    size_t len = tq_st_error_message(msg, &e, sizeof msg);
    assert_string_equal(msg, "tensor 'fc1.weight': shape [256, 2591] expected [256, 2592]");
    assert_int_equal(len, strlen(msg));
    /* a short buffer gets a NUL-terminated prefix and the full length back */
    char small[8];
    assert_int_equal(tq_st_error_message(small, &e, sizeof small), len);
    assert_string_equal(small, "tensor ");
    free(p);
    free(buf);
}

/* ---- malformed files: a 2-tensor list, files built here ---------------------------------- */

static const tq_st_tensor two_proto[2] = {
    {"w", 2, {2, 3}, NULL, NULL, TQ_ST_F32, NULL, NULL},
    {"b", 1, {3}, NULL, NULL, TQ_ST_F32, NULL, NULL},
};
#define W_OK_HDR "\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[0,24]}"
#define B_OK_HDR "\"b\":{\"dtype\":\"F32\",\"shape\":[3],\"data_offsets\":[24,36]}"
#define OK_HDR "{" W_OK_HDR "," B_OK_HDR "}"

static uint8_t file_buf[1 << 15];

/* 8-byte length (hlen, or the header's length when hlen is UINT64_MAX), header, data_len
 * bytes of float 1.5 */
static size_t mkfile(const char *header, size_t data_len, uint64_t hlen)
{
    size_t h = strlen(header);
    assert_true(8 + h + data_len <= sizeof file_buf);
    if (hlen == UINT64_MAX)
        hlen = h;
    for (int i = 0; i < 8; i++)
        file_buf[i] = (uint8_t)(hlen >> (8 * i));
    memcpy(file_buf + 8, header, h);
    for (size_t i = 0; i < data_len; i++) /* 1.5f = 0x3fc00000, little-endian */
        file_buf[8 + h + i] = (uint8_t[]){0x00, 0x00, 0xc0, 0x3f}[i % 4];
    return 8 + h + data_len;
}

/* loads file_buf[0..size) against two_proto; returns the status, err in *e, and checks that
 * dst was untouched on failure */
static tq_status load_two(tq_st_error *e, size_t size)
{
    float w[6], b[3];
    tq_st_tensor spec[2];
    tq_st_span spans[2];
    memcpy(spec, two_proto, sizeof spec);
    spec[0].dst = w;
    spec[1].dst = b;
    for (int i = 0; i < 6; i++)
        w[i] = -7.0f;
    for (int i = 0; i < 3; i++)
        b[i] = -7.0f;
    tq_status st = tq_st_load(spans, e, spec, file_buf, 2, size);
    float want = st ? -7.0f : 1.5f;
    for (int i = 0; i < 6; i++)
        assert_true(w[i] == want);
    for (int i = 0; i < 3; i++)
        assert_true(b[i] == want);
    if (st) { /* every error has a message */
        char msg[256];
        assert_true(tq_st_error_message(msg, e, sizeof msg) > 0);
        assert_true(strcmp(msg, "no error") != 0);
    }
    return st;
}

static void test_valid_variants_load(void **state)
{
    (void)state;
    static const char *const ok[] = {
        OK_HDR,
        "{" B_OK_HDR "," W_OK_HDR "}", /* any tensor order */
        /* whitespace everywhere JSON allows it, trailing spaces as padding */
        "{ \n\t\"w\" : { \"data_offsets\" : [ 0 , 24 ] , \"shape\" : [2,3],"
        " \"dtype\":\"F32\" } ,\r\n"
        B_OK_HDR " }    ",
        /* escaped key equal to "w" and "F32" with escapes */
        "{\"\\u0077\":{\"dtype\":\"\\u00463\\u0032\",\"shape\":[2,3],\"data_offsets\":[0,24]},"
        B_OK_HDR "}",
        /* metadata first, last, empty, with escapes and UTF-8 */
        "{\"__metadata__\":{\"format\":\"pt\",\"x\\n\":\"\xc3\xbc\\ud83d\\ude00\"}," W_OK_HDR
        "," B_OK_HDR "}",
        "{" W_OK_HDR "," B_OK_HDR ",\"__metadata__\":{}}",
        /* data in the other order in the file */
        "{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[12,36]},"
        "\"b\":{\"dtype\":\"F32\",\"shape\":[3],\"data_offsets\":[0,12]}}",
    };
    for (size_t i = 0; i < sizeof ok / sizeof ok[0]; i++) {
        tq_st_error e;
        size_t size = mkfile(ok[i], 36, UINT64_MAX);
        tq_status st = load_two(&e, size);
        if (st) {
            char msg[256];
            tq_st_error_message(msg, &e, sizeof msg);
            fail_msg("variant %zu refused: %s", i, msg);
        }
    }
}

typedef struct bad_case {
    const char *header;
    size_t data_len;
    tq_status st;
    tq_st_code code;
    const char *msg; /* substring of the message */
} bad_case;

static const bad_case bad_cases[] = {
    /* JSON syntax */
    {"", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "header must begin with '{'"},
    {" " OK_HDR, 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "at byte 8: header must begin with '{'"},
    {"[1]", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "must begin with '{'"},
    {"{" W_OK_HDR "," B_OK_HDR, 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "expected ',' or '}'"},
    {"{" W_OK_HDR "," B_OK_HDR ",}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "expected a string key"},
    {"{" W_OK_HDR " " B_OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "expected ',' or '}'"},
    {OK_HDR "x", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "unexpected bytes after the header object"},
    {OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "unexpected bytes after the header object"},
    {"{\"w\" " W_OK_HDR, 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "expected ':' after key"},
    {"{w:1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "expected a string key"},
    {"{\"w", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "unterminated string"},
    {"{\"w\\", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "unterminated string"},
    {"{\"\\x\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "invalid escape"},
    {"{\"\\u00g1\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "invalid \\u escape"},
    {"{\"\\u00", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "truncated \\u escape"},
    {"{\"\\ud800\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "unpaired surrogate"},
    {"{\"\\udc00\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "unpaired surrogate"},
    {"{\"\\ud800\\u0041\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "unpaired surrogate"},
    {"{\"a\tb\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "control character in string"},
    {"{\"\xc3\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "invalid UTF-8"},
    {"{\"\xc0\xaf\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "invalid UTF-8"},      /* overlong */
    {"{\"\xed\xa0\x80\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "invalid UTF-8"},  /* surrogate */
    {"{\"\xf4\x90\x80\x80\":1}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "invalid UTF-8"}, /* > 10FFFF */
    {"{\"w\":[]}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON, "tensor entry must be an object"},
    {"{\"w\":{\"dtype\":32,\"shape\":[2,3],\"data_offsets\":[0,24]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_JSON,
     "tensor 'w': invalid JSON header at byte 22: dtype must be a string"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,-3],\"data_offsets\":[0,24]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_JSON, "shape must be an array of non-negative integers"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3.0],\"data_offsets\":[0,24]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_JSON, "shape must be an array"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3e0],\"data_offsets\":[0,24]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_JSON, "shape must be an array"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,03],\"data_offsets\":[0,24]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_JSON, "leading zero"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3,],\"data_offsets\":[0,24]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_JSON, "shape must be an array"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2 3],\"data_offsets\":[0,24]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_JSON, "expected ',' or ']'"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":6,\"data_offsets\":[0,24]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_JSON, "shape must be an array"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[18446744073709551616],\"data_offsets\":[0,24]}}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_JSON, "integer too large"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[0]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_JSON, "data_offsets must have exactly 2 entries"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[0,24,36]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_JSON, "data_offsets must have exactly 2 entries"},
    {"{\"__metadata__\":{\"a\":1}," W_OK_HDR "," B_OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON,
     "__metadata__ values must be strings"},
    {"{\"__metadata__\":[]," W_OK_HDR "," B_OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_JSON,
     "__metadata__ must be an object"},
    /* duplicates */
    {"{" W_OK_HDR "," W_OK_HDR "," B_OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_DUPLICATE,
     "key 'w' appears twice in the header"},
    {"{" W_OK_HDR ",\"\\u0077\":{}," B_OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_DUPLICATE,
     "key 'w' appears twice"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"dtype\":\"F32\",\"data_offsets\":[0,24]},"
     B_OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_DUPLICATE, "key 'dtype' appears twice in 'w'"},
    {"{\"__metadata__\":{},\"__metadata__\":{}," W_OK_HDR "," B_OK_HDR "}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_DUPLICATE, "key '__metadata__' appears twice"},
    {"{\"__metadata__\":{\"a\":\"1\",\"b\":\"2\",\"\\u0061\":\"3\"}," W_OK_HDR "," B_OK_HDR "}",
     36, TQ_ERR_FORMAT, TQ_ST_E_DUPLICATE, "key 'a' appears twice in '__metadata__'"},
    /* tensors missing or extra, fields unknown or missing */
    {"{" W_OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_MISSING, "missing tensor 'b'"},
    {"{}", 36, TQ_ERR_FORMAT, TQ_ST_E_MISSING, "missing tensor 'w'"},
    {"{" W_OK_HDR "," B_OK_HDR ",\"extra\\n\":{}}", 36, TQ_ERR_FORMAT, TQ_ST_E_UNEXPECTED,
     "unexpected tensor 'extra\\x0a'"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[0,24],\"x\":1}," B_OK_HDR "}",
     36, TQ_ERR_FORMAT, TQ_ST_E_FIELD_UNKNOWN, "tensor 'w': unknown field 'x'"},
    {"{\"w\":{\"dtype\":\"F32\",\"data_offsets\":[0,24]}," B_OK_HDR "}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_FIELD_MISSING, "tensor 'w': missing field 'shape'"},
    {"{\"w\":{}," B_OK_HDR "}", 36, TQ_ERR_FORMAT, TQ_ST_E_FIELD_MISSING,
     "tensor 'w': missing field 'dtype'"},
    /* dtype and shape */
    {"{\"w\":{\"dtype\":\"F16\",\"shape\":[2,3],\"data_offsets\":[0,12]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_DTYPE, "tensor 'w': dtype F16 (expected F32)"},
    {"{\"w\":{\"dtype\":\"f32\",\"shape\":[2,3],\"data_offsets\":[0,24]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_DTYPE, "dtype f32"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[3,2],\"data_offsets\":[0,24]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_SHAPE, "tensor 'w': shape [3, 2] expected [2, 3]"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[6],\"data_offsets\":[0,24]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_SHAPE, "shape [6] expected [2, 3]"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[],\"data_offsets\":[0,24]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_SHAPE, "shape [] expected [2, 3]"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[1,1,1,1,1,1,1,1,2,3],\"data_offsets\":[0,24]}}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_SHAPE, "shape [1, 1, 1, 1, 1, 1, 1, 1, ...] expected [2, 3]"},
    /* offsets */
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[24,0]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_OFFSETS_ORDER, "tensor 'w': data_offsets [24, 0] end before begin"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[0,20]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_NBYTES, "tensor 'w': data_offsets [0, 20] span 20 bytes, expected 24"},
    {"{" W_OK_HDR "," B_OK_HDR "}", 35, TQ_ERR_FORMAT, TQ_ST_E_OFFSETS_RANGE,
     "tensor 'b': data_offsets [24, 36] past the end of the 35-byte data section"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],"
     "\"data_offsets\":[18446744073709551600,18446744073709551624]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_JSON, "integer too large"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],"
     "\"data_offsets\":[18446744073709551590,18446744073709551614]}}", 36, TQ_ERR_FORMAT,
     TQ_ST_E_OFFSETS_RANGE, "past the end"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[12,36]}," B_OK_HDR "}", 36,
     TQ_ERR_FORMAT, TQ_ST_E_OVERLAP, "tensors 'w' [12, 36] and 'b' [24, 36] overlap"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[4,28]},"
     "\"b\":{\"dtype\":\"F32\",\"shape\":[3],\"data_offsets\":[28,40]}}", 40, TQ_ERR_FORMAT,
     TQ_ST_E_HOLE, "data bytes [0, 4) of the 40-byte data section belong to no tensor"},
    {"{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[0,24]},"
     "\"b\":{\"dtype\":\"F32\",\"shape\":[3],\"data_offsets\":[28,40]}}", 40, TQ_ERR_FORMAT,
     TQ_ST_E_HOLE, "data bytes [24, 28)"},
    {OK_HDR, 40, TQ_ERR_FORMAT, TQ_ST_E_HOLE, "data bytes [36, 40) of the 40-byte"},
};

static void test_bad_headers_refused(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
        const bad_case *c = &bad_cases[i];
        size_t size = mkfile(c->header, c->data_len, UINT64_MAX);
        tq_st_error e;
        tq_status st = load_two(&e, size);
        char msg[512];
        tq_st_error_message(msg, &e, sizeof msg);
        if (st != c->st || e.code != c->code || !strstr(msg, c->msg))
            fail_msg("case %zu (%s): status %d code %d \"%s\", want %d %d \"%s\"", i, c->header,
                     st, e.code, msg, c->st, c->code, c->msg);
    }
}

static void test_header_length_checks(void **state)
{
    (void)state;
    tq_st_error e;
    /* shorter than the length field */
    for (size_t n = 0; n < 8; n++) {
        mkfile("", 0, 0);
        assert_int_equal(load_two(&e, n), TQ_ERR_FORMAT);
        assert_int_equal(e.code, TQ_ST_E_SHORT);
    }
    expect_message(&e, "file is 7 bytes, too short");
    /* huge: refused before anything is read past the length */
    size_t size = mkfile(OK_HDR, 36, (uint64_t)1 << 62);
    assert_int_equal(load_two(&e, size), TQ_ERR_FORMAT);
    assert_int_equal(e.code, TQ_ST_E_HEADER_LIMIT);
    expect_message(&e, "header length 4611686018427387904 exceeds the limit of 1048576 bytes");
    size = mkfile(OK_HDR, 36, UINT64_MAX - 1);
    assert_int_equal(load_two(&e, size), TQ_ERR_FORMAT);
    assert_int_equal(e.code, TQ_ST_E_HEADER_LIMIT);
    size = mkfile(OK_HDR, 36, TQ_ST_MAX_HEADER + 1);
    assert_int_equal(load_two(&e, size), TQ_ERR_FORMAT);
    assert_int_equal(e.code, TQ_ST_E_HEADER_LIMIT);
    /* under the cap but past the end of the file */
    size = mkfile(OK_HDR, 36, strlen(OK_HDR) + 37);
    assert_int_equal(load_two(&e, size), TQ_ERR_FORMAT);
    assert_int_equal(e.code, TQ_ST_E_HEADER_PAST_END);
    expect_message(&e, "exceeds the 148 bytes that follow the length field");
    /* a NUL byte inside the declared header is trailing garbage, not an end */
    size = mkfile(OK_HDR "_", 36, UINT64_MAX);
    file_buf[8 + strlen(OK_HDR)] = '\0';
    assert_int_equal(load_two(&e, size), TQ_ERR_FORMAT);
    expect_message(&e, "at byte 120: unexpected bytes after the header object");
    /* one byte short of the header: the JSON is cut, not read past */
    size = mkfile(OK_HDR, 0, UINT64_MAX);
    assert_int_equal(load_two(&e, size - 1), TQ_ERR_FORMAT);
    assert_int_equal(e.code, TQ_ST_E_HEADER_PAST_END);
}

/* every prefix of a valid file is refused; none crashes or reads past its end (ASan) */
static void test_every_truncation_refused(void **state)
{
    (void)state;
    size_t full = mkfile(OK_HDR, 36, UINT64_MAX);
    tq_st_error e;
    assert_int_equal(load_two(&e, full), TQ_OK);
    for (size_t n = 0; n < full; n++) {
        /* a fresh heap copy of exactly n bytes, so ASan sees any overread */
        uint8_t *copy = malloc(n ? n : 1);
        assert_non_null(copy);
        memcpy(copy, file_buf, n);
        float w[6], b[3];
        tq_st_tensor spec[2];
        tq_st_span spans[2];
        memcpy(spec, two_proto, sizeof spec);
        spec[0].dst = w;
        spec[1].dst = b;
        tq_status st = tq_st_load(spans, &e, spec, copy, 2, n);
        assert_int_not_equal(st, TQ_OK);
        free(copy);
    }
}

/* Every single-byte change of the length field or the header (12 replacement bytes at each
 * of the 8 + strlen(OK_HDR) positions) is refused with a message, and never crashes; a
 * "change" to the byte already there loads as the original file does. */
static void test_header_byte_mutations(void **state)
{
    (void)state;
    static const uint8_t repl[] = {0, '"', '\\', '{', '}', '[', ']', ',', ':', '9', ' ', 0xff};
    size_t h = strlen(OK_HDR);
    int real = 0, refused = 0, same = 0;
    for (size_t pos = 0; pos < 8 + h; pos++)
        for (size_t r = 0; r < sizeof repl; r++) {
            size_t size = mkfile(OK_HDR, 36, UINT64_MAX);
            const int changed = file_buf[pos] != repl[r];
            file_buf[pos] = repl[r];
            uint8_t *copy = malloc(size);
            assert_non_null(copy);
            memcpy(copy, file_buf, size);
            tq_st_tensor spec[2];
            tq_st_span spans[2];
            float w[6], b[3];
            tq_st_error e;
            memcpy(spec, two_proto, sizeof spec);
            spec[0].dst = w;
            spec[1].dst = b;
            tq_status st = tq_st_load(spans, &e, spec, copy, 2, size);
            if (changed) {
                real++;
                if (st == TQ_OK)
                    fail_msg("byte %zu set to 0x%02x: the changed file loads", pos, repl[r]);
                char msg[256];
                assert_true(tq_st_error_message(msg, &e, sizeof msg) > 0);
                refused++;
            } else {
                assert_int_equal(st, TQ_OK);
                same++;
            }
            free(copy);
        }
    printf("header mutations: %d changed the file, %d refused; %d left it as it was\n", real,
           refused, same);
    assert_int_equal(real + same, (int)((8 + h) * sizeof repl));
    assert_int_equal(refused, real);
}

static void test_nonfinite_values_refused(void **state)
{
    (void)state;
    static const uint32_t bad[] = {0x7fc00000u, 0xffc00001u, 0x7f800000u, 0xff800000u,
                                   0x7f800001u};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        size_t size = mkfile(OK_HDR, 36, UINT64_MAX);
        uint8_t *v = file_buf + 8 + strlen(OK_HDR) + 24 + 4 * 2; /* b[2] */
        for (int i = 0; i < 4; i++)
            v[i] = (uint8_t)(bad[k] >> (8 * i));
        tq_st_error e;
        assert_int_equal(load_two(&e, size), TQ_ERR_RANGE);
        assert_int_equal(e.code, TQ_ST_E_NONFINITE);
        assert_int_equal(e.a, 2);
        assert_int_equal(e.b, bad[k]);
    }
    tq_st_error e;
    size_t size = mkfile(OK_HDR, 36, UINT64_MAX);
    file_buf[8 + strlen(OK_HDR) + 3] = 0x7f;
    file_buf[8 + strlen(OK_HDR) + 2] = 0x80;
    assert_int_equal(load_two(&e, size), TQ_ERR_RANGE);
    expect_message(&e, "tensor 'w': element 0 is not finite (bits 0x7f800000)");
}

static void test_metadata_entry_limit(void **state)
{
    (void)state;
    char hdr[8192];
    for (int n = TQ_ST_MAX_METADATA; n <= TQ_ST_MAX_METADATA + 1; n++) {
        size_t len = (size_t)snprintf(hdr, sizeof hdr, "{\"__metadata__\":{");
        for (int i = 0; i < n; i++)
            len += (size_t)snprintf(hdr + len, sizeof hdr - len, "%s\"k%d\":\"v\"",
                                    i ? "," : "", i);
        snprintf(hdr + len, sizeof hdr - len, "}," W_OK_HDR "," B_OK_HDR "}");
        tq_st_error e;
        tq_status st = load_two(&e, mkfile(hdr, 36, UINT64_MAX));
        if (n == TQ_ST_MAX_METADATA)
            assert_int_equal(st, TQ_OK);
        else {
            assert_int_equal(st, TQ_ERR_FORMAT);
            expect_message(&e, "too many __metadata__ entries");
        }
    }
}

/* parse-only use (e.g. tensors used in place in flash) and validate-only load (dst NULL) */
static void test_parse_spans_and_check_only(void **state)
{
    (void)state;
    size_t size = mkfile("{\"b\":{\"dtype\":\"F32\",\"shape\":[3],\"data_offsets\":[0,12]},"
                         "\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[12,36]}}  ",
                         36, UINT64_MAX);
    size_t h = size - 36;
    tq_st_span spans[2];
    tq_st_error e;
    assert_int_equal(tq_st_parse(spans, &e, two_proto, file_buf, 2, size), TQ_OK);
    assert_int_equal(spans[0].offset, h + 12);
    assert_int_equal(spans[0].nbytes, 24);
    assert_int_equal(spans[1].offset, h);
    assert_int_equal(spans[1].nbytes, 12);
    assert_int_equal(tq_st_load(spans, &e, two_proto, file_buf, 2, size), TQ_OK);
}

/* ---- writer errors ---------------------------------------------------------------------- */

static void test_writer_refuses_bad_input(void **state)
{
    (void)state;
    float w[6] = {1, 2, 3, 4, 5, 6}, b[3] = {7, 8, 9};
    tq_st_tensor spec[2];
    memcpy(spec, two_proto, sizeof spec);
    spec[0].src = w;
    spec[1].src = b;
    size_t size, written;
    tq_st_error e;
    assert_int_equal(tq_st_save_size(&size, &e, spec, 2), TQ_OK);
    assert_true(size <= sizeof file_buf);
    assert_int_equal(tq_st_save(file_buf, &written, &e, spec, sizeof file_buf, 2), TQ_OK);
    assert_int_equal(written, size);
    float w2[6], b2[3];
    tq_st_tensor back[2];
    tq_st_span spans[2];
    memcpy(back, two_proto, sizeof back);
    back[0].dst = w2;
    back[1].dst = b2;
    assert_int_equal(tq_st_load(spans, &e, back, file_buf, 2, written), TQ_OK);
    assert_memory_equal(w2, w, sizeof w);
    assert_memory_equal(b2, b, sizeof b);
    /* non-finite values are not written */
    b[1] = bits_to_float(0x7fc00000u);
    memset(file_buf, 0x5a, 16);
    assert_int_equal(tq_st_save(file_buf, &written, &e, spec, sizeof file_buf, 2), TQ_ERR_RANGE);
    assert_int_equal(written, 0);
    assert_int_equal(file_buf[0], 0x5a);
    expect_message(&e, "tensor 'b': element 1 is not finite");
    b[1] = 8;
    /* invalid lists */
    static const char *const names[][2] = {
        {"w", "w"}, {"w", "__metadata__"}, {"w", ""}, {"w", "\xc3"},
    };
    static const char *const why[] = {"name appears twice", "reserved", "empty name",
                                      "not valid UTF-8"};
    for (int k = 0; k < 4; k++) {
        spec[0].name = names[k][0];
        spec[1].name = names[k][1];
        assert_int_equal(tq_st_save_size(&size, &e, spec, 2), TQ_ERR_ARG);
        assert_int_equal(e.code, TQ_ST_E_SPEC);
        expect_message(&e, why[k]);
        assert_int_equal(tq_st_parse((tq_st_span[2]){{0}}, &e, spec, file_buf, 2, 100),
                         TQ_ERR_ARG);
    }
    memcpy(spec, two_proto, sizeof spec);
    spec[0].ndim = TQ_ST_MAX_NDIM + 1;
    assert_int_equal(tq_st_save_size(&size, &e, spec, 2), TQ_ERR_ARG);
    expect_message(&e, "ndim out of range");
    /* a size that cannot exist */
    memcpy(spec, two_proto, sizeof spec);
    spec[0].ndim = 2;
    spec[0].shape[0] = UINT64_MAX / 2;
    spec[0].shape[1] = 3;
    assert_int_equal(tq_st_save_size(&size, &e, spec, 2), TQ_ERR_RANGE);
    assert_int_equal(e.code, TQ_ST_E_TOO_BIG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_torch_small_fixture_loads),
        cmocka_unit_test(test_torch_fixture_with_metadata_loads),
        cmocka_unit_test(test_writer_matches_reference_bytes),
        cmocka_unit_test(test_metadata_writer_and_reader),
        cmocka_unit_test(test_torch_net_fixture_loads),
        cmocka_unit_test(test_net_writer_matches_block_fixture),
        cmocka_unit_test(test_net_round_trip_bit_exact),
        cmocka_unit_test(test_net_shape_message),
        cmocka_unit_test(test_valid_variants_load),
        cmocka_unit_test(test_bad_headers_refused),
        cmocka_unit_test(test_header_length_checks),
        cmocka_unit_test(test_every_truncation_refused),
        cmocka_unit_test(test_header_byte_mutations),
        cmocka_unit_test(test_nonfinite_values_refused),
        cmocka_unit_test(test_metadata_entry_limit),
        cmocka_unit_test(test_parse_spans_and_check_only),
        cmocka_unit_test(test_writer_refuses_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
