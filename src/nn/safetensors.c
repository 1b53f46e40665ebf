/* tinyq — safetensors reader and writer (see safetensors.h for the accepted format).
 *
 * The JSON header is parsed by hand: the core must build for microcontrollers, where there is
 * no JSON library and no heap. The parser only knows the shape of a safetensors header
 * (object of objects and integer arrays), so it needs no recursion and no storage: strings
 * are validated in place and compared through a decoding iterator. */
#include "tinyq/safetensors.h"

#include <float.h>
#include <string.h>

/* values are moved as IEEE-754 binary32 bit patterns */
typedef char st_float_is_binary32[(sizeof(float) == 4 && FLT_MANT_DIG == 24 &&
                                   FLT_MAX_EXP == 128) ? 1 : -1];

#define META_KEY "__metadata__"

/* ---- small helpers ---------------------------------------------------------------------- */

static uint32_t rd_u32le(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static void wr_u32le(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static int bits_finite(uint32_t u) { return (u & 0x7f800000u) != 0x7f800000u; }

static uint32_t float_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    return u;
}

/* element count of an expected tensor, saturating at UINT64_MAX */
static uint64_t spec_count(const tq_st_tensor *t)
{
    uint64_t c = 1;
    for (int d = 0; d < t->ndim; d++) {
        uint64_t s = t->shape[d];
        if (s != 0 && c > UINT64_MAX / s)
            return UINT64_MAX;
        c *= s;
    }
    return c;
}

/* bytes of one element, and the dtype's name in the header */
static unsigned elem_size(int dtype)
{
    return dtype == TQ_ST_I8 ? 1u : dtype == TQ_ST_I16 ? 2u : 4u;
}

static const char *dtype_name(int dtype)
{
    return dtype == TQ_ST_I8    ? "I8"
           : dtype == TQ_ST_I16 ? "I16"
           : dtype == TQ_ST_I32 ? "I32"
                                : "F32";
}

/* data bytes of an expected tensor, saturating at UINT64_MAX */
static uint64_t spec_bytes(const tq_st_tensor *t)
{
    uint64_t count = spec_count(t), es = elem_size(t->dtype);
    return count > UINT64_MAX / es ? UINT64_MAX : count * es;
}

static void err_clear(tq_st_error *e)
{
    memset(e, 0, sizeof *e);
}

/* copies a C string into a name field, marking truncation with "..." */
static void name_copy(char *dst, const char *src)
{
    size_t i = 0;
    for (; src[i] && i < TQ_ST_ERR_NAME - 1; i++)
        dst[i] = src[i];
    dst[i] = '\0';
    if (src[i])
        memcpy(dst + TQ_ST_ERR_NAME - 4, "...", 4);
}

/* Length of a valid UTF-8 sequence starting at s[0] (at most n bytes), 0 if invalid:
 * rejects overlong forms, surrogates and code points above U+10FFFF. */
static size_t utf8_len(const uint8_t *s, size_t n)
{
    uint8_t c = s[0];
    size_t len;
    uint8_t lo = 0x80, hi = 0xbf; /* allowed range of the second byte */
    if (c < 0x80)
        return 1;
    if (c >= 0xc2 && c <= 0xdf)
        len = 2;
    else if (c >= 0xe0 && c <= 0xef) {
        len = 3;
        if (c == 0xe0)
            lo = 0xa0;
        if (c == 0xed)
            hi = 0x9f;
    } else if (c >= 0xf0 && c <= 0xf4) {
        len = 4;
        if (c == 0xf0)
            lo = 0x90;
        if (c == 0xf4)
            hi = 0x8f;
    } else
        return 0;
    if (n < len || s[1] < lo || s[1] > hi)
        return 0;
    for (size_t k = 2; k < len; k++)
        if ((s[k] & 0xc0) != 0x80)
            return 0;
    return len;
}

static int utf8_valid(const char *s)
{
    size_t n = strlen(s);
    for (size_t i = 0; i < n;) {
        size_t l = utf8_len((const uint8_t *)s + i, n - i);
        if (l == 0)
            return 0;
        i += l;
    }
    return 1;
}

/* ---- JSON strings ----------------------------------------------------------------------- */

typedef struct jparse {
    const uint8_t *s; /* the header */
    size_t n;         /* header length */
    size_t i;         /* read position */
    tq_st_error *err;
} jparse;

static tq_status jfail(jparse *p, const char *what)
{
    p->err->code = TQ_ST_E_JSON;
    p->err->what = what;
    p->err->pos = 8 + (uint64_t)p->i;
    return TQ_ERR_FORMAT;
}

static void jws(jparse *p)
{
    while (p->i < p->n && (p->s[p->i] == ' ' || p->s[p->i] == '\t' || p->s[p->i] == '\n' ||
                           p->s[p->i] == '\r'))
        p->i++;
}

static tq_status jexpect(jparse *p, uint8_t c, const char *what)
{
    jws(p);
    if (p->i >= p->n || p->s[p->i] != c)
        return jfail(p, what);
    p->i++;
    return TQ_OK;
}

static int hexval(uint8_t c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    return -1;
}

/* four hex digits at s[i..i+3] (bounds checked by the caller), -1 if not hex */
static long hex4(const uint8_t *s)
{
    long v = 0;
    for (int k = 0; k < 4; k++) {
        int h = hexval(s[k]);
        if (h < 0)
            return -1;
        v = v * 16 + h;
    }
    return v;
}

/* A string token: *b.. *e are the raw bytes between the quotes, already validated. */
typedef struct jstr {
    size_t b, e;
} jstr;

/* Parses and validates a JSON string at the read position (after whitespace). */
static tq_status jstring(jparse *p, jstr *out, const char *what)
{
    jws(p);
    if (p->i >= p->n || p->s[p->i] != '"')
        return jfail(p, what);
    p->i++;
    out->b = p->i;
    for (;;) {
        if (p->i >= p->n)
            return jfail(p, "unterminated string");
        uint8_t c = p->s[p->i];
        if (c == '"')
            break;
        if (c < 0x20)
            return jfail(p, "control character in string");
        if (c == '\\') {
            if (p->i + 1 >= p->n)
                return jfail(p, "unterminated string");
            uint8_t x = p->s[p->i + 1];
            if (x == 'u') {
                if (p->n - p->i < 6)
                    return jfail(p, "truncated \\u escape");
                long cp = hex4(p->s + p->i + 2);
                if (cp < 0)
                    return jfail(p, "invalid \\u escape");
                if (cp >= 0xdc00 && cp <= 0xdfff)
                    return jfail(p, "unpaired surrogate in \\u escape");
                if (cp >= 0xd800 && cp <= 0xdbff) {
                    long lo = -1;
                    if (p->n - p->i >= 12 && p->s[p->i + 6] == '\\' && p->s[p->i + 7] == 'u')
                        lo = hex4(p->s + p->i + 8);
                    if (lo < 0xdc00 || lo > 0xdfff)
                        return jfail(p, "unpaired surrogate in \\u escape");
                    p->i += 6;
                }
                p->i += 6;
            } else if (x == '"' || x == '\\' || x == '/' || x == 'b' || x == 'f' || x == 'n' ||
                       x == 'r' || x == 't') {
                p->i += 2;
            } else
                return jfail(p, "invalid escape in string");
        } else {
            size_t l = utf8_len(p->s + p->i, p->n - p->i);
            if (l == 0)
                return jfail(p, "invalid UTF-8 in string");
            p->i += l;
        }
    }
    out->e = p->i;
    p->i++; /* closing quote */
    return TQ_OK;
}

/* Iterates the decoded UTF-8 bytes of a validated string token. */
typedef struct jstr_it {
    const uint8_t *s;
    size_t i, e;
    uint8_t pend[4];
    unsigned npend, ipend;
} jstr_it;

static void jstr_it_init(jstr_it *it, const uint8_t *s, jstr t)
{
    it->s = s;
    it->i = t.b;
    it->e = t.e;
    it->npend = it->ipend = 0;
}

/* next byte, or -1 at the end */
static int jstr_next(jstr_it *it)
{
    if (it->ipend < it->npend)
        return it->pend[it->ipend++];
    if (it->i >= it->e)
        return -1;
    uint8_t c = it->s[it->i++];
    if (c != '\\')
        return c;
    uint8_t x = it->s[it->i++];
    switch (x) {
    case 'b': return '\b';
    case 'f': return '\f';
    case 'n': return '\n';
    case 'r': return '\r';
    case 't': return '\t';
    case 'u': break;
    default: return x; /* '"', '\\', '/' */
    }
    unsigned long cp = (unsigned long)hex4(it->s + it->i);
    it->i += 4;
    if (cp >= 0xd800 && cp <= 0xdbff) { /* validated: a low surrogate follows */
        unsigned long lo = (unsigned long)hex4(it->s + it->i + 2);
        it->i += 6;
        cp = 0x10000 + ((cp - 0xd800) << 10) + (lo - 0xdc00);
    }
    if (cp < 0x80)
        return (int)cp;
    if (cp < 0x800) {
        it->pend[0] = (uint8_t)(0xc0 | cp >> 6);
        it->pend[1] = (uint8_t)(0x80 | (cp & 0x3f));
        it->npend = 2;
    } else if (cp < 0x10000) {
        it->pend[0] = (uint8_t)(0xe0 | cp >> 12);
        it->pend[1] = (uint8_t)(0x80 | ((cp >> 6) & 0x3f));
        it->pend[2] = (uint8_t)(0x80 | (cp & 0x3f));
        it->npend = 3;
    } else {
        it->pend[0] = (uint8_t)(0xf0 | cp >> 18);
        it->pend[1] = (uint8_t)(0x80 | ((cp >> 12) & 0x3f));
        it->pend[2] = (uint8_t)(0x80 | ((cp >> 6) & 0x3f));
        it->pend[3] = (uint8_t)(0x80 | (cp & 0x3f));
        it->npend = 4;
    }
    it->ipend = 1;
    return it->pend[0];
}

/* decoded string equals the C string z */
static int jstr_eq(const uint8_t *s, jstr t, const char *z)
{
    jstr_it it;
    jstr_it_init(&it, s, t);
    for (size_t k = 0;; k++) {
        int c = jstr_next(&it);
        if (c < 0)
            return z[k] == '\0';
        if (z[k] == '\0' || (uint8_t)z[k] != (unsigned)c)
            return 0;
    }
}

static int jstr_eq2(const uint8_t *s, jstr a, jstr b)
{
    jstr_it ia, ib;
    jstr_it_init(&ia, s, a);
    jstr_it_init(&ib, s, b);
    for (;;) {
        int ca = jstr_next(&ia), cb = jstr_next(&ib);
        if (ca != cb)
            return 0;
        if (ca < 0)
            return 1;
    }
}

/* decoded string into a name field (NUL bytes kept as is end the text early: fine for a
 * message) */
static void jstr_copy(char *dst, size_t cap, const uint8_t *s, jstr t)
{
    jstr_it it;
    jstr_it_init(&it, s, t);
    size_t k = 0;
    int c;
    while ((c = jstr_next(&it)) >= 0 && k < cap - 1)
        dst[k++] = (char)c;
    dst[k] = '\0';
    if (c >= 0 && cap >= 4)
        memcpy(dst + cap - 4, "...", 4);
}

/* ---- JSON numbers and arrays ------------------------------------------------------------ */

static tq_status ju64(jparse *p, uint64_t *v, const char *what)
{
    jws(p);
    if (p->i >= p->n || p->s[p->i] < '0' || p->s[p->i] > '9')
        return jfail(p, what);
    uint64_t x = 0;
    size_t start = p->i;
    while (p->i < p->n && p->s[p->i] >= '0' && p->s[p->i] <= '9') {
        unsigned dgt = (unsigned)(p->s[p->i] - '0');
        if (x > (UINT64_MAX - dgt) / 10)
            return jfail(p, "integer too large");
        x = x * 10 + dgt;
        p->i++;
    }
    if (p->s[start] == '0' && p->i - start > 1) {
        p->i = start;
        return jfail(p, "leading zero in number");
    }
    if (p->i < p->n && (p->s[p->i] == '.' || p->s[p->i] == 'e' || p->s[p->i] == 'E')) {
        p->i = start;
        return jfail(p, what);
    }
    *v = x;
    return TQ_OK;
}

/* Array of non-negative integers; keeps the first cap values, counts all in *count. */
static tq_status ju64_array(jparse *p, uint64_t *vals, int *count, int cap, const char *what)
{
    tq_status st = jexpect(p, '[', what);
    if (st)
        return st;
    int k = 0;
    jws(p);
    if (p->i < p->n && p->s[p->i] == ']') {
        p->i++;
        *count = 0;
        return TQ_OK;
    }
    for (;;) {
        uint64_t v;
        if ((st = ju64(p, &v, what)) != TQ_OK)
            return st;
        if (k < cap)
            vals[k] = v;
        if (k == 1000000) /* bounded by the header length anyway; keeps int from overflowing */
            return jfail(p, "array too long");
        k++;
        jws(p);
        if (p->i < p->n && p->s[p->i] == ',') {
            p->i++;
            continue;
        }
        if (p->i < p->n && p->s[p->i] == ']') {
            p->i++;
            break;
        }
        return jfail(p, "expected ',' or ']' in array");
    }
    *count = k;
    return TQ_OK;
}

/* ',' -> 1 (more members), '}' -> 0 (end), else error */
static tq_status jnext_member(jparse *p, int *more)
{
    jws(p);
    if (p->i < p->n && p->s[p->i] == ',') {
        p->i++;
        *more = 1;
        return TQ_OK;
    }
    if (p->i < p->n && p->s[p->i] == '}') {
        p->i++;
        *more = 0;
        return TQ_OK;
    }
    return jfail(p, "expected ',' or '}' in object");
}

/* '{' then either '}' (*empty = 1) or the first member follows */
static tq_status jopen_object(jparse *p, int *empty, const char *what)
{
    tq_status st = jexpect(p, '{', what);
    if (st)
        return st;
    jws(p);
    *empty = p->i < p->n && p->s[p->i] == '}';
    if (*empty)
        p->i++;
    return TQ_OK;
}

/* ---- the header ------------------------------------------------------------------------- */

/* {"k": "v", ...}: string values, no duplicate keys, at most TQ_ST_MAX_METADATA entries */
static tq_status parse_metadata(jparse *p)
{
    int empty, more = 1;
    tq_status st = jopen_object(p, &empty, "__metadata__ must be an object");
    if (st || empty)
        return st;
    size_t first = p->i; /* start of the first member, for the duplicate rescan */
    for (int m = 0; more; m++) {
        jstr key, val;
        if (m == TQ_ST_MAX_METADATA)
            return jfail(p, "too many __metadata__ entries");
        if ((st = jstring(p, &key, "expected a string key in __metadata__")) != TQ_OK)
            return st;
        /* rescan the m earlier members (already validated) for the same key */
        jparse q = *p;
        q.i = first;
        for (int j = 0; j < m; j++) {
            jstr k2, v2;
            int dummy;
            (void)jstring(&q, &k2, "");
            (void)jexpect(&q, ':', "");
            (void)jstring(&q, &v2, "");
            (void)jnext_member(&q, &dummy);
            if (jstr_eq2(p->s, key, k2)) {
                p->err->code = TQ_ST_E_DUPLICATE;
                name_copy(p->err->name, META_KEY);
                jstr_copy(p->err->name2, TQ_ST_ERR_NAME, p->s, key);
                return TQ_ERR_FORMAT;
            }
        }
        if ((st = jexpect(p, ':', "expected ':' after key")) != TQ_OK)
            return st;
        if ((st = jstring(p, &val, "__metadata__ values must be strings")) != TQ_OK)
            return st;
        if ((st = jnext_member(p, &more)) != TQ_OK)
            return st;
    }
    return TQ_OK;
}

static tq_status shape_error(tq_st_error *e, const tq_st_tensor *t, const uint64_t *shape,
                             int ndim)
{
    e->code = TQ_ST_E_SHAPE;
    e->ndim = ndim;
    e->ndim_expected = t->ndim;
    for (int d = 0; d < TQ_ST_MAX_NDIM; d++) {
        e->shape[d] = d < ndim ? shape[d] : 0;
        e->shape_expected[d] = d < t->ndim ? t->shape[d] : 0;
    }
    name_copy(e->name, t->name);
    return TQ_ERR_FORMAT;
}

/* {"dtype": "F32", "shape": [...], "data_offsets": [b, e]} for expected tensor t */
static tq_status parse_tensor(jparse *p, tq_st_span *span, const tq_st_tensor *t,
                              uint64_t data_len)
{
    static const char *const fields[3] = {"dtype", "shape", "data_offsets"};
    int seen[3] = {0, 0, 0};
    jstr dtype = {0, 0};
    uint64_t shape[TQ_ST_MAX_NDIM], offs[2] = {0, 0};
    int ndim = 0, noffs = 0, empty, more = 1;
    tq_status st = jopen_object(p, &empty, "tensor entry must be an object");
    if (st)
        return st;
    while (!empty && more) {
        jstr key;
        int f;
        if ((st = jstring(p, &key, "expected a string key")) != TQ_OK)
            return st;
        for (f = 0; f < 3; f++)
            if (jstr_eq(p->s, key, fields[f]))
                break;
        if (f == 3) {
            p->err->code = TQ_ST_E_FIELD_UNKNOWN;
            name_copy(p->err->name, t->name);
            jstr_copy(p->err->name2, TQ_ST_ERR_NAME, p->s, key);
            return TQ_ERR_FORMAT;
        }
        if (seen[f]) {
            p->err->code = TQ_ST_E_DUPLICATE;
            name_copy(p->err->name, t->name);
            name_copy(p->err->name2, fields[f]);
            return TQ_ERR_FORMAT;
        }
        seen[f] = 1;
        if ((st = jexpect(p, ':', "expected ':' after key")) != TQ_OK)
            return st;
        if (f == 0)
            st = jstring(p, &dtype, "dtype must be a string");
        else if (f == 1)
            st = ju64_array(p, shape, &ndim, TQ_ST_MAX_NDIM,
                            "shape must be an array of non-negative integers");
        else {
            st = ju64_array(p, offs, &noffs, 2,
                            "data_offsets must be an array of non-negative integers");
            if (st == TQ_OK && noffs != 2)
                st = jfail(p, "data_offsets must have exactly 2 entries");
        }
        if (st)
            return st;
        if ((st = jnext_member(p, &more)) != TQ_OK)
            return st;
    }
    for (int f = 0; f < 3; f++)
        if (!seen[f]) {
            p->err->code = TQ_ST_E_FIELD_MISSING;
            name_copy(p->err->name, t->name);
            name_copy(p->err->name2, fields[f]);
            return TQ_ERR_FORMAT;
        }
    tq_st_error *e = p->err;
    if (!jstr_eq(p->s, dtype, dtype_name(t->dtype))) {
        e->code = TQ_ST_E_DTYPE;
        name_copy(e->name, t->name);
        jstr_copy(e->dtype, sizeof e->dtype, p->s, dtype);
        e->what = dtype_name(t->dtype);
        return TQ_ERR_FORMAT;
    }
    if (ndim != t->ndim)
        return shape_error(e, t, shape, ndim);
    for (int d = 0; d < ndim; d++)
        if (shape[d] != t->shape[d])
            return shape_error(e, t, shape, ndim);
    e->a = offs[0];
    e->b = offs[1];
    if (offs[0] > offs[1]) {
        e->code = TQ_ST_E_OFFSETS_ORDER;
        name_copy(e->name, t->name);
        return TQ_ERR_FORMAT;
    }
    uint64_t want = spec_bytes(t);
    if (offs[1] - offs[0] != want) {
        e->code = TQ_ST_E_NBYTES;
        e->c = want;
        name_copy(e->name, t->name);
        return TQ_ERR_FORMAT;
    }
    if (offs[1] > data_len) {
        e->code = TQ_ST_E_OFFSETS_RANGE;
        e->c = data_len;
        name_copy(e->name, t->name);
        return TQ_ERR_FORMAT;
    }
    e->a = e->b = 0;
    span->offset = (size_t)offs[0]; /* rebased onto the file by the caller */
    span->nbytes = (size_t)want;
    span->found = 1;
    return TQ_OK;
}

static tq_status check_spec(tq_st_error *e, const tq_st_tensor *spec, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        const tq_st_tensor *t = &spec[k];
        TQ_ASSERT(t->name != NULL);
        e->code = TQ_ST_E_SPEC;
        name_copy(e->name, t->name);
        if (t->ndim < 0 || t->ndim > TQ_ST_MAX_NDIM)
            e->what = "ndim out of range";
        else if (t->dtype != TQ_ST_F32 && t->dtype != TQ_ST_I8 && t->dtype != TQ_ST_I16 &&
                 t->dtype != TQ_ST_I32)
            e->what = "unknown dtype";
        else if (t->name[0] == '\0')
            e->what = "empty name";
        else if (strcmp(t->name, META_KEY) == 0)
            e->what = "the name __metadata__ is reserved";
        else if (!utf8_valid(t->name))
            e->what = "name is not valid UTF-8";
        for (size_t j = 0; j < k && !e->what; j++)
            if (strcmp(spec[j].name, t->name) == 0)
                e->what = "name appears twice";
        if (e->what)
            return TQ_ERR_ARG;
    }
    err_clear(e);
    return TQ_OK;
}

static tq_status st_parse(tq_st_span *spans, tq_st_error *e, const tq_st_tensor *spec,
                          const uint8_t *file, size_t n, size_t size)
{
    TQ_ASSERT(spans != NULL || n == 0);
    TQ_ASSERT(spec != NULL || n == 0);
    TQ_ASSERT(file != NULL || size == 0);
    err_clear(e);
    tq_status st = check_spec(e, spec, n);
    if (st)
        return st;
    for (size_t k = 0; k < n; k++)
        spans[k].offset = spans[k].nbytes = 0, spans[k].found = 0;

    if (size < 8) {
        e->code = TQ_ST_E_SHORT;
        e->a = size;
        return TQ_ERR_FORMAT;
    }
    uint64_t hlen = (uint64_t)rd_u32le(file) | (uint64_t)rd_u32le(file + 4) << 32;
    if (hlen > TQ_ST_MAX_HEADER) {
        e->code = TQ_ST_E_HEADER_LIMIT;
        e->a = hlen;
        e->b = TQ_ST_MAX_HEADER;
        return TQ_ERR_FORMAT;
    }
    if (hlen > size - 8) {
        e->code = TQ_ST_E_HEADER_PAST_END;
        e->a = hlen;
        e->b = size - 8;
        return TQ_ERR_FORMAT;
    }
    uint64_t data_len = size - 8 - hlen;
    jparse p = {file + 8, (size_t)hlen, 0, e};
    if (hlen == 0 || file[8] != '{')
        return jfail(&p, "header must begin with '{'");

    int empty, more = 1, seen_meta = 0;
    if ((st = jopen_object(&p, &empty, "")) != TQ_OK)
        return st;
    while (!empty && more) {
        jstr key;
        if ((st = jstring(&p, &key, "expected a string key")) != TQ_OK)
            return st;
        size_t key_pos = key.b - 1;
        if ((st = jexpect(&p, ':', "expected ':' after key")) != TQ_OK)
            return st;
        if (jstr_eq(p.s, key, META_KEY)) {
            if (seen_meta) {
                e->code = TQ_ST_E_DUPLICATE;
                name_copy(e->name, META_KEY);
                return TQ_ERR_FORMAT;
            }
            seen_meta = 1;
            st = parse_metadata(&p);
        } else {
            size_t k = 0;
            while (k < n && !jstr_eq(p.s, key, spec[k].name))
                k++;
            if (k == n || spans[k].found) {
                e->code = k == n ? TQ_ST_E_UNEXPECTED : TQ_ST_E_DUPLICATE;
                e->pos = 8 + (uint64_t)key_pos;
                jstr_copy(e->name, TQ_ST_ERR_NAME, p.s, key);
                return TQ_ERR_FORMAT;
            }
            st = parse_tensor(&p, &spans[k], &spec[k], data_len);
            if (st && e->name[0] == '\0')
                name_copy(e->name, spec[k].name);
        }
        if (st)
            return st;
        if ((st = jnext_member(&p, &more)) != TQ_OK)
            return st;
    }
    jws(&p);
    if (p.i != p.n)
        return jfail(&p, "unexpected bytes after the header object");

    for (size_t k = 0; k < n; k++)
        if (!spans[k].found) {
            e->code = TQ_ST_E_MISSING;
            name_copy(e->name, spec[k].name);
            return TQ_ERR_FORMAT;
        }
    /* pairwise overlap: n is small (every tensor was expected) */
    uint64_t covered = 0;
    for (size_t k = 0; k < n; k++) {
        uint64_t b = spans[k].offset, en = b + spans[k].nbytes;
        for (size_t j = 0; j < k; j++) {
            uint64_t b2 = spans[j].offset, e2 = b2 + spans[j].nbytes;
            if (b < e2 && b2 < en) {
                e->code = TQ_ST_E_OVERLAP;
                name_copy(e->name, spec[j].name);
                name_copy(e->name2, spec[k].name);
                e->a = b2, e->b = e2, e->c = b, e->d = en;
                return TQ_ERR_FORMAT;
            }
        }
        covered += spans[k].nbytes;
    }
    /* disjoint and inside the data section, so equal sizes mean every byte is covered */
    if (covered != data_len) {
        uint64_t hole = 0, next = data_len;
        for (int moved = 1; moved;) { /* walk the chain of adjacent tensors from 0 */
            moved = 0;
            for (size_t k = 0; k < n; k++)
                if (spans[k].nbytes && spans[k].offset == hole) {
                    hole += spans[k].nbytes;
                    moved = 1;
                }
        }
        for (size_t k = 0; k < n; k++)
            if (spans[k].nbytes && spans[k].offset > hole && spans[k].offset < next)
                next = spans[k].offset;
        e->code = TQ_ST_E_HOLE;
        e->a = hole, e->b = next, e->c = data_len;
        return TQ_ERR_FORMAT;
    }
    for (size_t k = 0; k < n; k++)
        spans[k].offset += (size_t)(8 + hlen);
    return TQ_OK;
}

static tq_status st_load(tq_st_span *spans, tq_st_error *e, const tq_st_tensor *spec,
                         const uint8_t *file, size_t n, size_t size)
{
    tq_status st = st_parse(spans, e, spec, file, n, size);
    if (st)
        return st;
    /* check every value before writing any, so a refused file changes nothing */
    for (size_t k = 0; k < n; k++) {
        const uint8_t *src = file + spans[k].offset;
        if (spec[k].dtype != TQ_ST_F32)
            continue; /* integers are all valid */
        for (size_t i = 0; i < spans[k].nbytes / 4; i++) {
            uint32_t u = rd_u32le(src + 4 * i);
            if (!bits_finite(u)) {
                e->code = TQ_ST_E_NONFINITE;
                name_copy(e->name, spec[k].name);
                e->a = i;
                e->b = u;
                return TQ_ERR_RANGE;
            }
        }
    }
    for (size_t k = 0; k < n; k++) {
        const uint8_t *src = file + spans[k].offset;
        if (spec[k].dtype == TQ_ST_I8) {
            if (spec[k].idst)
                memcpy(spec[k].idst, src, spans[k].nbytes);
            continue;
        }
        if (spec[k].dtype == TQ_ST_I16) {
            for (size_t i = 0; spec[k].idst && i < spans[k].nbytes / 2; i++) {
                int16_t v = (int16_t)(uint16_t)((uint16_t)src[2 * i] |
                                                (uint16_t)src[2 * i + 1] << 8);
                memcpy((uint8_t *)spec[k].idst + 2 * i, &v, 2);
            }
            continue;
        }
        if (spec[k].dtype == TQ_ST_I32) {
            for (size_t i = 0; spec[k].idst && i < spans[k].nbytes / 4; i++) {
                int32_t v = (int32_t)rd_u32le(src + 4 * i);
                memcpy((uint8_t *)spec[k].idst + 4 * i, &v, 4);
            }
            continue;
        }
        if (!spec[k].dst)
            continue;
        for (size_t i = 0; i < spans[k].nbytes / 4; i++) {
            uint32_t u = rd_u32le(src + 4 * i);
            memcpy(&spec[k].dst[i], &u, 4);
        }
    }
    return TQ_OK;
}

/* ---- writer ----------------------------------------------------------------------------- */

/* Output that counts every byte and stores those that fit (p may be NULL to only count). */
typedef struct sink {
    uint8_t *p;
    size_t cap, len;
    int overflow; /* len wrapped */
} sink;

static void put(sink *s, uint8_t c)
{
    if (s->p && s->len < s->cap)
        s->p[s->len] = c;
    if (s->len == SIZE_MAX)
        s->overflow = 1;
    else
        s->len++;
}

static void put_str(sink *s, const char *z)
{
    while (*z)
        put(s, (uint8_t)*z++);
}

static void put_u64(sink *s, uint64_t v)
{
    char d[20];
    int k = 0;
    do {
        d[k++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    while (k)
        put(s, (uint8_t)d[--k]);
}

/* JSON string as serde_json (the reference writer) escapes it */
static void put_json_str(sink *s, const char *z)
{
    static const char hex[] = "0123456789abcdef";
    put(s, '"');
    for (; *z; z++) {
        uint8_t c = (uint8_t)*z;
        if (c == '"' || c == '\\') {
            put(s, '\\');
            put(s, c);
        } else if (c < 0x20) {
            put(s, '\\');
            switch (c) {
            case '\b': put(s, 'b'); break;
            case '\f': put(s, 'f'); break;
            case '\n': put(s, 'n'); break;
            case '\r': put(s, 'r'); break;
            case '\t': put(s, 't'); break;
            default:
                put_str(s, "u00");
                put(s, (uint8_t)hex[c >> 4]);
                put(s, (uint8_t)hex[c & 15]);
            }
        } else
            put(s, c);
    }
    put(s, '"');
}

/* The header (padded) and the data length; header bytes go to s. */
static tq_status emit_header(sink *s, uint64_t *data_len, tq_st_error *e,
                             const tq_st_tensor *spec, size_t n, const tq_st_meta *meta,
                             size_t n_meta)
{
    uint64_t off = 0;
    put(s, '{');
    if (n_meta > 0) {
        put_json_str(s, META_KEY);
        put_str(s, ":{");
        for (size_t k = 0; k < n_meta; k++) {
            if (k)
                put(s, ',');
            put_json_str(s, meta[k].key);
            put(s, ':');
            put_json_str(s, meta[k].value);
        }
        put(s, '}');
        if (n)
            put(s, ',');
    }
    for (size_t k = 0; k < n; k++) {
        uint64_t nb = spec_bytes(&spec[k]);
        if (nb > UINT64_MAX - off) {
            e->code = TQ_ST_E_TOO_BIG;
            name_copy(e->name, spec[k].name);
            return TQ_ERR_RANGE;
        }
        if (k)
            put(s, ',');
        put_json_str(s, spec[k].name);
        put_str(s, ":{\"dtype\":\"");
        put_str(s, dtype_name(spec[k].dtype));
        put_str(s, "\",\"shape\":[");
        for (int d = 0; d < spec[k].ndim; d++) {
            if (d)
                put(s, ',');
            put_u64(s, spec[k].shape[d]);
        }
        put_str(s, "],\"data_offsets\":[");
        put_u64(s, off);
        put(s, ',');
        put_u64(s, off + nb);
        put_str(s, "]}");
        off += nb;
    }
    put(s, '}');
    while (s->len % 8 != 0 && !s->overflow) /* so the data starts 8-byte aligned */
        put(s, ' ');
    if (s->overflow || s->len > TQ_ST_MAX_HEADER) {
        e->code = TQ_ST_E_TOO_BIG;
        e->what = "header exceeds TQ_ST_MAX_HEADER";
        return TQ_ERR_RANGE;
    }
    *data_len = off;
    return TQ_OK;
}

/* metadata keys: non-empty, unique, UTF-8; values UTF-8; at most TQ_ST_MAX_METADATA */
static tq_status check_meta(tq_st_error *e, const tq_st_meta *meta, size_t n_meta)
{
    if (n_meta > TQ_ST_MAX_METADATA) {
        e->code = TQ_ST_E_SPEC;
        e->what = "too many __metadata__ entries";
        return TQ_ERR_ARG;
    }
    for (size_t k = 0; k < n_meta; k++) {
        if (meta[k].key == NULL || meta[k].value == NULL || meta[k].key[0] == '\0' ||
            !utf8_valid(meta[k].key) || !utf8_valid(meta[k].value)) {
            e->code = TQ_ST_E_SPEC;
            e->what = "a __metadata__ key is empty or a key or value is not UTF-8";
            return TQ_ERR_ARG;
        }
        for (size_t j = 0; j < k; j++)
            if (strcmp(meta[j].key, meta[k].key) == 0) {
                e->code = TQ_ST_E_DUPLICATE;
                name_copy(e->name, META_KEY);
                name_copy(e->name2, meta[k].key);
                return TQ_ERR_ARG;
            }
    }
    return TQ_OK;
}

static tq_status st_save_size(size_t *size, tq_st_error *e, const tq_st_tensor *spec, size_t n,
                              const tq_st_meta *meta, size_t n_meta)
{
    TQ_ASSERT(size != NULL);
    TQ_ASSERT(spec != NULL || n == 0);
    TQ_ASSERT(meta != NULL || n_meta == 0);
    err_clear(e);
    tq_status st = check_spec(e, spec, n);
    if (st)
        return st;
    if ((st = check_meta(e, meta, n_meta)) != TQ_OK)
        return st;
    sink s = {NULL, 0, 0, 0};
    uint64_t data_len;
    if ((st = emit_header(&s, &data_len, e, spec, n, meta, n_meta)) != TQ_OK)
        return st;
    if (data_len > (uint64_t)(SIZE_MAX - 8 - s.len)) {
        e->code = TQ_ST_E_TOO_BIG;
        return TQ_ERR_RANGE;
    }
    *size = 8 + s.len + (size_t)data_len;
    return TQ_OK;
}

static tq_status st_save(uint8_t *buf, size_t *written, tq_st_error *e, const tq_st_tensor *spec,
                         size_t cap, size_t n, const tq_st_meta *meta, size_t n_meta)
{
    size_t total;
    TQ_ASSERT(buf != NULL || cap == 0);
    TQ_ASSERT(written != NULL);
    *written = 0;
    tq_status st = st_save_size(&total, e, spec, n, meta, n_meta);
    if (st)
        return st;
    if (cap < total)
        return TQ_ERR_SIZE;
    for (size_t k = 0; k < n; k++) {
        uint64_t count = spec_count(&spec[k]);
        if (spec[k].dtype != TQ_ST_F32) {
            TQ_ASSERT(spec[k].isrc != NULL || count == 0);
            continue;
        }
        TQ_ASSERT(spec[k].src != NULL || count == 0);
        for (uint64_t i = 0; i < count; i++)
            if (!bits_finite(float_bits(spec[k].src[i]))) {
                e->code = TQ_ST_E_NONFINITE;
                name_copy(e->name, spec[k].name);
                e->a = i;
                e->b = float_bits(spec[k].src[i]);
                return TQ_ERR_RANGE;
            }
    }
    sink s = {buf + 8, cap - 8, 0, 0};
    uint64_t data_len;
    if ((st = emit_header(&s, &data_len, e, spec, n, meta, n_meta)) != TQ_OK)
        return st;
    wr_u32le(buf, (uint32_t)s.len);
    wr_u32le(buf + 4, (uint32_t)((uint64_t)s.len >> 32));
    uint8_t *d = buf + 8 + s.len;
    for (size_t k = 0; k < n; k++) {
        uint64_t count = spec_count(&spec[k]);
        if (spec[k].dtype == TQ_ST_I8) {
            memcpy(d, spec[k].isrc, (size_t)count);
            d += count;
        } else if (spec[k].dtype == TQ_ST_I16) {
            for (uint64_t i = 0; i < count; i++, d += 2) {
                int16_t v;
                memcpy(&v, (const uint8_t *)spec[k].isrc + 2 * i, 2);
                d[0] = (uint8_t)(uint16_t)v;
                d[1] = (uint8_t)((uint16_t)v >> 8);
            }
        } else if (spec[k].dtype == TQ_ST_I32) {
            for (uint64_t i = 0; i < count; i++, d += 4) {
                int32_t v;
                memcpy(&v, (const uint8_t *)spec[k].isrc + 4 * i, 4);
                wr_u32le(d, (uint32_t)v);
            }
        } else {
            for (uint64_t i = 0; i < count; i++, d += 4)
                wr_u32le(d, float_bits(spec[k].src[i]));
        }
    }
    *written = total;
    return TQ_OK;
}

/* ---- public entry points: err may be NULL ----------------------------------------------- */

tq_status tq_st_parse(tq_st_span *spans, tq_st_error *err, const tq_st_tensor *spec,
                      const uint8_t *file, size_t n, size_t size)
{
    tq_st_error scratch;
    return st_parse(spans, err ? err : &scratch, spec, file, n, size);
}

tq_status tq_st_load(tq_st_span *spans, tq_st_error *err, const tq_st_tensor *spec,
                     const uint8_t *file, size_t n, size_t size)
{
    tq_st_error scratch;
    return st_load(spans, err ? err : &scratch, spec, file, n, size);
}

tq_status tq_st_save_size(size_t *size, tq_st_error *err, const tq_st_tensor *spec, size_t n)
{
    tq_st_error scratch;
    return st_save_size(size, err ? err : &scratch, spec, n, NULL, 0);
}

tq_status tq_st_save(uint8_t *buf, size_t *written, tq_st_error *err, const tq_st_tensor *spec,
                     size_t cap, size_t n)
{
    tq_st_error scratch;
    return st_save(buf, written, err ? err : &scratch, spec, cap, n, NULL, 0);
}

tq_status tq_st_save_meta_size(size_t *size, tq_st_error *err, const tq_st_tensor *spec,
                               const tq_st_meta *meta, size_t n, size_t n_meta)
{
    tq_st_error scratch;
    return st_save_size(size, err ? err : &scratch, spec, n, meta, n_meta);
}

tq_status tq_st_save_meta(uint8_t *buf, size_t *written, tq_st_error *err,
                          const tq_st_tensor *spec, const tq_st_meta *meta, size_t cap, size_t n,
                          size_t n_meta)
{
    tq_st_error scratch;
    return st_save(buf, written, err ? err : &scratch, spec, cap, n, meta, n_meta);
}

/* skips one JSON value of an already validated header */
static tq_status jskip_value(jparse *p)
{
    jws(p);
    if (p->i >= p->n)
        return jfail(p, "expected a value");
    uint8_t c0 = p->s[p->i];
    if (c0 == '"') {
        jstr t;
        return jstring(p, &t, "expected a value");
    }
    if (c0 != '{' && c0 != '[') { /* number or literal */
        while (p->i < p->n && !strchr(",}] \t\r\n", p->s[p->i]))
            p->i++;
        return TQ_OK;
    }
    int depth = 0;
    do {
        if (p->i >= p->n)
            return jfail(p, "unterminated value");
        uint8_t c = p->s[p->i];
        if (c == '"') {
            jstr t;
            tq_status st = jstring(p, &t, "");
            if (st)
                return st;
            continue;
        }
        if (c == '{' || c == '[')
            depth++;
        else if (c == '}' || c == ']')
            depth--;
        p->i++;
    } while (depth > 0);
    return TQ_OK;
}

tq_status tq_st_meta_get(char *value, int *found, const uint8_t *file, const char *key,
                         size_t cap, size_t size)
{
    TQ_ASSERT(found != NULL && key != NULL && (value != NULL || cap == 0));
    *found = 0;
    if (cap)
        value[0] = '\0';
    tq_st_error scratch;
    err_clear(&scratch);
    if (file == NULL || size < 8)
        return TQ_ERR_FORMAT;
    uint64_t hlen = (uint64_t)rd_u32le(file) | (uint64_t)rd_u32le(file + 4) << 32;
    if (hlen > TQ_ST_MAX_HEADER || hlen > size - 8)
        return TQ_ERR_FORMAT;
    jparse p = {file + 8, (size_t)hlen, 0, &scratch};
    int empty, more = 1;
    tq_status st = jopen_object(&p, &empty, "");
    while (st == TQ_OK && !empty && more) {
        jstr k;
        if ((st = jstring(&p, &k, "")) != TQ_OK || (st = jexpect(&p, ':', "")) != TQ_OK)
            break;
        if (!jstr_eq(p.s, k, META_KEY)) {
            if ((st = jskip_value(&p)) != TQ_OK)
                break;
        } else {
            int e2, m2 = 1;
            if ((st = jopen_object(&p, &e2, "")) != TQ_OK)
                break;
            while (!e2 && m2) {
                jstr mk, mv;
                if ((st = jstring(&p, &mk, "")) != TQ_OK || (st = jexpect(&p, ':', "")) != TQ_OK ||
                    (st = jstring(&p, &mv, "")) != TQ_OK)
                    return TQ_ERR_FORMAT;
                if (jstr_eq(p.s, mk, key)) {
                    jstr_it it;
                    jstr_it_init(&it, p.s, mv);
                    size_t len = 0;
                    int c;
                    while ((c = jstr_next(&it)) >= 0) {
                        if (len + 1 >= cap)
                            return TQ_ERR_SIZE;
                        value[len++] = (char)c;
                    }
                    if (cap)
                        value[len] = '\0';
                    *found = 1;
                    return TQ_OK;
                }
                if ((st = jnext_member(&p, &m2)) != TQ_OK)
                    return TQ_ERR_FORMAT;
            }
        }
        if ((st = jnext_member(&p, &more)) != TQ_OK)
            break;
    }
    return st == TQ_OK ? TQ_OK : TQ_ERR_FORMAT;
}

/* ---- messages --------------------------------------------------------------------------- */

typedef struct msg {
    char *p;
    size_t cap, len;
} msg;

static void m_ch(msg *m, char c)
{
    if (m->len + 1 < m->cap)
        m->p[m->len] = c;
    m->len++;
}

static void m_str(msg *m, const char *z)
{
    while (*z)
        m_ch(m, *z++);
}

static void m_u64(msg *m, uint64_t v)
{
    char d[20];
    int k = 0;
    do {
        d[k++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    while (k)
        m_ch(m, d[--k]);
}

static void m_hex32(msg *m, uint64_t v)
{
    static const char hex[] = "0123456789abcdef";
    m_str(m, "0x");
    for (int sh = 28; sh >= 0; sh -= 4)
        m_ch(m, hex[(v >> sh) & 15]);
}

/* text from the file with control bytes shown as \xNN, so it cannot garble a terminal */
static void m_esc(msg *m, const char *z)
{
    static const char hex[] = "0123456789abcdef";
    for (; *z; z++) {
        uint8_t c = (uint8_t)*z;
        if (c < 0x20 || c == 0x7f) {
            m_str(m, "\\x");
            m_ch(m, hex[c >> 4]);
            m_ch(m, hex[c & 15]);
        } else
            m_ch(m, (char)c);
    }
}

static void m_name(msg *m, const char *z)
{
    m_ch(m, '\'');
    m_esc(m, z);
    m_ch(m, '\'');
}

static void m_shape(msg *m, const uint64_t *shape, int ndim)
{
    m_ch(m, '[');
    for (int d = 0; d < ndim && d < TQ_ST_MAX_NDIM; d++) {
        if (d)
            m_str(m, ", ");
        m_u64(m, shape[d]);
    }
    if (ndim > TQ_ST_MAX_NDIM)
        m_str(m, ", ...");
    m_ch(m, ']');
}

static void m_pair(msg *m, uint64_t a, uint64_t b)
{
    m_ch(m, '[');
    m_u64(m, a);
    m_str(m, ", ");
    m_u64(m, b);
    m_ch(m, ']');
}

static void m_tensor(msg *m, const tq_st_error *e)
{
    m_str(m, "tensor ");
    m_name(m, e->name);
    m_str(m, ": ");
}

size_t tq_st_error_message(char *buf, const tq_st_error *e, size_t cap)
{
    TQ_ASSERT(e != NULL);
    TQ_ASSERT(buf != NULL || cap == 0);
    msg m = {buf, cap, 0};
    switch (e->code) {
    case TQ_ST_OK: m_str(&m, "no error"); break;
    case TQ_ST_E_SHORT:
        m_str(&m, "file is ");
        m_u64(&m, e->a);
        m_str(&m, " bytes, too short for the 8-byte header length");
        break;
    case TQ_ST_E_HEADER_LIMIT:
        m_str(&m, "header length ");
        m_u64(&m, e->a);
        m_str(&m, " exceeds the limit of ");
        m_u64(&m, e->b);
        m_str(&m, " bytes");
        break;
    case TQ_ST_E_HEADER_PAST_END:
        m_str(&m, "header length ");
        m_u64(&m, e->a);
        m_str(&m, " exceeds the ");
        m_u64(&m, e->b);
        m_str(&m, " bytes that follow the length field (truncated file?)");
        break;
    case TQ_ST_E_JSON:
        if (e->name[0])
            m_tensor(&m, e);
        m_str(&m, "invalid JSON header at byte ");
        m_u64(&m, e->pos);
        m_str(&m, ": ");
        m_str(&m, e->what ? e->what : "syntax error");
        break;
    case TQ_ST_E_UNEXPECTED:
        m_str(&m, "unexpected tensor ");
        m_name(&m, e->name);
        break;
    case TQ_ST_E_DUPLICATE:
        m_str(&m, "key ");
        if (e->name2[0]) {
            m_name(&m, e->name2);
            m_str(&m, " appears twice in ");
            m_name(&m, e->name);
        } else {
            m_name(&m, e->name);
            m_str(&m, " appears twice in the header");
        }
        break;
    case TQ_ST_E_MISSING:
        m_str(&m, "missing tensor ");
        m_name(&m, e->name);
        break;
    case TQ_ST_E_FIELD_UNKNOWN:
        m_tensor(&m, e);
        m_str(&m, "unknown field ");
        m_name(&m, e->name2);
        break;
    case TQ_ST_E_FIELD_MISSING:
        m_tensor(&m, e);
        m_str(&m, "missing field ");
        m_name(&m, e->name2);
        break;
    case TQ_ST_E_DTYPE:
        m_tensor(&m, e);
        m_str(&m, "dtype ");
        m_esc(&m, e->dtype);
        m_str(&m, " (expected ");
        m_str(&m, e->what ? e->what : "F32");
        m_str(&m, ")");
        break;
    case TQ_ST_E_SHAPE:
        m_tensor(&m, e);
        m_str(&m, "shape ");
        m_shape(&m, e->shape, e->ndim);
        m_str(&m, " expected ");
        m_shape(&m, e->shape_expected, e->ndim_expected);
        break;
    case TQ_ST_E_OFFSETS_ORDER:
        m_tensor(&m, e);
        m_str(&m, "data_offsets ");
        m_pair(&m, e->a, e->b);
        m_str(&m, " end before begin");
        break;
    case TQ_ST_E_OFFSETS_RANGE:
        m_tensor(&m, e);
        m_str(&m, "data_offsets ");
        m_pair(&m, e->a, e->b);
        m_str(&m, " past the end of the ");
        m_u64(&m, e->c);
        m_str(&m, "-byte data section (truncated file?)");
        break;
    case TQ_ST_E_NBYTES:
        m_tensor(&m, e);
        m_str(&m, "data_offsets ");
        m_pair(&m, e->a, e->b);
        m_str(&m, " span ");
        m_u64(&m, e->b - e->a);
        m_str(&m, " bytes, expected ");
        m_u64(&m, e->c);
        break;
    case TQ_ST_E_OVERLAP:
        m_str(&m, "tensors ");
        m_name(&m, e->name);
        m_ch(&m, ' ');
        m_pair(&m, e->a, e->b);
        m_str(&m, " and ");
        m_name(&m, e->name2);
        m_ch(&m, ' ');
        m_pair(&m, e->c, e->d);
        m_str(&m, " overlap");
        break;
    case TQ_ST_E_HOLE:
        m_str(&m, "data bytes [");
        m_u64(&m, e->a);
        m_str(&m, ", ");
        m_u64(&m, e->b);
        m_str(&m, ") of the ");
        m_u64(&m, e->c);
        m_str(&m, "-byte data section belong to no tensor");
        break;
    case TQ_ST_E_NONFINITE:
        m_tensor(&m, e);
        m_str(&m, "element ");
        m_u64(&m, e->a);
        m_str(&m, " is not finite (bits ");
        m_hex32(&m, e->b);
        m_ch(&m, ')');
        break;
    case TQ_ST_E_SPEC:
        m_str(&m, "invalid tensor list: ");
        m_name(&m, e->name);
        m_str(&m, ": ");
        m_str(&m, e->what ? e->what : "invalid");
        break;
    case TQ_ST_E_TOO_BIG:
        m_str(&m, "file too large");
        if (e->what) {
            m_str(&m, ": ");
            m_str(&m, e->what);
        }
        break;
    default: m_str(&m, "unknown error"); break;
    }
    if (cap)
        buf[m.len < cap ? m.len : cap - 1] = '\0';
    return m.len;
}

/* ---- the network ------------------------------------------------------------------------ */

void tq_st_net_spec(tq_st_tensor *spec, float *dst, const float *src)
{
    size_t n;
    const tq_net_tensor *t = tq_net_tensors(&n);
    TQ_ASSERT(spec != NULL && n == TQ_NET_N_TENSORS);
    for (size_t k = 0; k < n; k++) {
        memset(&spec[k], 0, sizeof spec[k]);
        spec[k].name = t[k].name;
        spec[k].ndim = t[k].ndim;
        for (int d = 0; d < t[k].ndim; d++)
            spec[k].shape[d] = (uint64_t)t[k].shape[d];
        spec[k].dst = dst ? dst + t[k].offset : NULL;
        spec[k].src = src ? src + t[k].offset : NULL;
    }
}

tq_status tq_st_net_load(float *params, tq_st_error *err, const uint8_t *file, size_t size)
{
    tq_st_tensor spec[TQ_NET_N_TENSORS];
    tq_st_span spans[TQ_NET_N_TENSORS];
    TQ_ASSERT(params != NULL);
    tq_st_net_spec(spec, params, NULL);
    return tq_st_load(spans, err, spec, file, TQ_NET_N_TENSORS, size);
}

size_t tq_st_net_save_size(void)
{
    tq_st_tensor spec[TQ_NET_N_TENSORS];
    size_t size = 0;
    tq_st_net_spec(spec, NULL, NULL);
    tq_status st = tq_st_save_size(&size, NULL, spec, TQ_NET_N_TENSORS);
    TQ_ASSERT(st == TQ_OK); /* the table is constant and valid */
    (void)st;
    return size;
}

size_t tq_st_net_save_meta_size(const tq_st_meta *meta, size_t n_meta)
{
    tq_st_tensor spec[TQ_NET_N_TENSORS];
    size_t size = 0;
    tq_st_net_spec(spec, NULL, NULL);
    if (tq_st_save_meta_size(&size, NULL, spec, meta, TQ_NET_N_TENSORS, n_meta) != TQ_OK)
        return 0;
    return size;
}

tq_status tq_st_net_save_meta(uint8_t *buf, size_t *written, tq_st_error *err,
                              const float *params, const tq_st_meta *meta, size_t cap,
                              size_t n_meta)
{
    tq_st_tensor spec[TQ_NET_N_TENSORS];
    TQ_ASSERT(params != NULL);
    tq_st_net_spec(spec, NULL, params);
    return tq_st_save_meta(buf, written, err, spec, meta, cap, TQ_NET_N_TENSORS, n_meta);
}

tq_status tq_st_net_save(uint8_t *buf, size_t *written, tq_st_error *err, const float *params,
                         size_t cap)
{
    tq_st_tensor spec[TQ_NET_N_TENSORS];
    TQ_ASSERT(params != NULL);
    tq_st_net_spec(spec, NULL, params);
    return tq_st_save(buf, written, err, spec, cap, TQ_NET_N_TENSORS);
}
