/* tinyq — safetensors reader and writer for float32 tensors, in caller buffers.
 *
 * File layout (https://github.com/huggingface/safetensors): 8-byte little-endian header
 * length H, H bytes of JSON header, then the data section. The header is one JSON object:
 *   {"__metadata__": {"k": "v", ...},                     (optional, string -> string)
 *    "<name>": {"dtype": "F32", "shape": [d0, ...], "data_offsets": [begin, end]}, ...}
 * offsets count bytes from the start of the data section.
 *
 * Generic over a caller list of expected tensors (tq_st_tensor); the network is one such list
 * (tq_st_net_*, built from tq_net_tensors()). The reader is strict, so a file either loads
 * exactly as specified or is refused with a tq_st_error that names the problem:
 *  - H <= file size - 8 and H <= TQ_ST_MAX_HEADER; the header starts with '{' and only JSON
 *    whitespace may follow the closing '}' (the reference writer pads with spaces);
 *  - strict JSON (RFC 8259 strings with escapes, valid UTF-8, no duplicate keys, no trailing
 *    commas); tensor objects have exactly dtype, shape, data_offsets; shape and offsets are
 *    non-negative integers; __metadata__ values are strings (validated, then ignored);
 *  - exactly the expected tensors (none missing, none extra), each with the expected dtype
 *    (F32, I8, I16 or I32) and shape, end - begin == element size * element count, offsets inside
 *    the data section;
 *  - no two tensors overlap and every data byte belongs to a tensor (as the reference
 *    implementation demands: no holes, no trailing bytes);
 *  - tq_st_load also refuses non-finite F32 values (NaN, inf).
 * Floats are assembled from little-endian bytes, so big-endian hosts read and write correct
 * files; float must be IEEE-754 binary32 (checked at compile time).
 *
 * The writer produces what the reference (Python/Rust) writer produces for the same list:
 * compact JSON, no __metadata__ (tq_st_save_meta adds one), header padded with spaces to a multiple of 8 bytes. It keeps
 * the caller's tensor order (the reference sorts by name); for the network that is block
 * order, so the data section is the parameter block byte for byte. */
#ifndef TINYQ_SAFETENSORS_H
#define TINYQ_SAFETENSORS_H

#include <stddef.h>
#include <stdint.h>

#include "tinyq/config.h"
#include "tinyq/net.h"
#include "tinyq/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Largest header accepted (bytes). The reference implementation allows 100 MB; tinyq's
 * tensor lists need under 1 KB, so 1 MiB leaves ample room for metadata while bounding the
 * parse time (duplicate metadata keys are found by rescanning). */
#ifndef TQ_ST_MAX_HEADER
#define TQ_ST_MAX_HEADER 1048576u
#endif

/* Largest number of __metadata__ entries accepted (the duplicate check is quadratic). */
#ifndef TQ_ST_MAX_METADATA
#define TQ_ST_MAX_METADATA 64
#endif

#define TQ_ST_MAX_NDIM 8   /* most dimensions of an expected tensor */
#define TQ_ST_ERR_NAME 64  /* bytes kept of a name in tq_st_error, NUL included */

/* Element types (dtype in the header). A zero-initialised tq_st_tensor is F32. */
#define TQ_ST_F32 0 /* "F32": dst / src */
#define TQ_ST_I8 1  /* "I8": idst / isrc point to int8_t */
#define TQ_ST_I32 2 /* "I32": idst / isrc point to int32_t (little-endian in the file) */
#define TQ_ST_I16 3 /* "I16": idst / isrc point to int16_t (little-endian in the file) */

/* One expected tensor. */
typedef struct tq_st_tensor {
    const char *name;                /* UTF-8, NUL-terminated; not "__metadata__" */
    int ndim;                        /* 0..TQ_ST_MAX_NDIM (0 = scalar, one element) */
    uint64_t shape[TQ_ST_MAX_NDIM];  /* PyTorch shape; entries past ndim are ignored */
    float *dst;                      /* F32 load: (element count) receives the values, or NULL */
    const float *src;                /* F32 save: (element count) values to write */
    int dtype;                       /* TQ_ST_F32 (0), TQ_ST_I8, TQ_ST_I16 or TQ_ST_I32 */
    void *idst;                      /* integer load: (element count) receives them, or NULL */
    const void *isrc;                /* integer save: (element count) values to write */
} tq_st_tensor;

/* Where an expected tensor's data lies in the file (filled by parse and load). */
typedef struct tq_st_span {
    size_t offset;  /* first byte, counted from the start of the file */
    size_t nbytes;  /* element size * element count */
    int found;      /* 1 once the header named this tensor */
} tq_st_span;

typedef enum tq_st_code {
    TQ_ST_OK = 0,
    TQ_ST_E_SHORT,          /* a = file size: fewer than 8 bytes */
    TQ_ST_E_HEADER_LIMIT,   /* a = header length, b = TQ_ST_MAX_HEADER */
    TQ_ST_E_HEADER_PAST_END,/* a = header length, b = bytes after the length field */
    TQ_ST_E_JSON,           /* what = problem, pos = byte offset in the file, name = tensor */
    TQ_ST_E_UNEXPECTED,     /* name = tensor in the file that is not expected */
    TQ_ST_E_DUPLICATE,      /* name = key that appears twice */
    TQ_ST_E_MISSING,        /* name = expected tensor absent from the file */
    TQ_ST_E_FIELD_UNKNOWN,  /* name = tensor, name2 = unknown field */
    TQ_ST_E_FIELD_MISSING,  /* name = tensor, name2 = missing field */
    TQ_ST_E_DTYPE,          /* name = tensor, dtype = dtype found */
    TQ_ST_E_SHAPE,          /* name = tensor, ndim/shape found, ndim_expected/shape_expected */
    TQ_ST_E_OFFSETS_ORDER,  /* name = tensor, a = begin > b = end */
    TQ_ST_E_OFFSETS_RANGE,  /* name = tensor, [a, b] = offsets, c = data section size */
    TQ_ST_E_NBYTES,         /* name = tensor, [a, b] = offsets, c = expected byte count */
    TQ_ST_E_OVERLAP,        /* name [a, b] and name2 [c, d] overlap */
    TQ_ST_E_HOLE,           /* data bytes [a, b) belong to no tensor, c = data section size */
    TQ_ST_E_NONFINITE,      /* name = tensor, a = element index, b = its bit pattern */
    TQ_ST_E_SPEC,           /* the caller's list is invalid: what = why, name = tensor */
    TQ_ST_E_TOO_BIG         /* writer: the file would exceed size_t or TQ_ST_MAX_HEADER */
} tq_st_code;

/* Detail of a failed call; tq_st_error_message() turns it into one line of English. */
typedef struct tq_st_error {
    tq_st_code code;
    const char *what;                /* static text, or NULL */
    uint64_t pos;                    /* byte offset in the file (TQ_ST_E_JSON) */
    uint64_t a, b, c, d;             /* numbers, meaning per code */
    char name[TQ_ST_ERR_NAME];       /* a tensor or key name; "..." ends a truncated one */
    char name2[TQ_ST_ERR_NAME];
    char dtype[16];
    int ndim, ndim_expected;         /* ndim counts every dimension found */
    uint64_t shape[TQ_ST_MAX_NDIM], shape_expected[TQ_ST_MAX_NDIM];
} tq_st_error;

/* Validates the header of a safetensors file and finds each expected tensor's data. Does not
 * look at the values. Returns TQ_OK, TQ_ERR_FORMAT (err says why) or TQ_ERR_ARG (bad list).
 * err may be NULL. */
tq_status tq_st_parse(tq_st_span *spans,          /* (n) out */
                      tq_st_error *err,           /* out, or NULL */
                      const tq_st_tensor *spec,   /* (n) expected tensors */
                      const uint8_t *file,        /* (size) the whole file */
                      size_t n, size_t size);

/* tq_st_parse, then checks that every value is finite (TQ_ERR_RANGE otherwise) and only then
 * copies each tensor to its dst, so a refused file leaves every dst untouched. A NULL dst
 * only checks that tensor (e.g. to use it in place, at spans[k].offset). */
tq_status tq_st_load(tq_st_span *spans,           /* (n) out */
                     tq_st_error *err,            /* out, or NULL */
                     const tq_st_tensor *spec,    /* (n) expected tensors, dst written */
                     const uint8_t *file,         /* (size) the whole file */
                     size_t n, size_t size);

/* Exact size in bytes of the file tq_st_save writes for this list (n may be 0). TQ_ERR_ARG for
 * an invalid list (a name empty, repeated, "__metadata__" or not UTF-8; ndim out of range),
 * TQ_ERR_RANGE if the file would not fit size_t or the header exceeds TQ_ST_MAX_HEADER. */
tq_status tq_st_save_size(size_t *size,            /* out */
                          tq_st_error *err,        /* out, or NULL */
                          const tq_st_tensor *spec,/* (n) */
                          size_t n);

/* Writes the file into buf. TQ_ERR_SIZE if cap < tq_st_save_size(); TQ_ERR_RANGE if a value
 * is not finite (err names it), since such a file would not load. *written = bytes used. */
tq_status tq_st_save(uint8_t *buf,                 /* (cap) out */
                     size_t *written,              /* out */
                     tq_st_error *err,             /* out, or NULL */
                     const tq_st_tensor *spec,     /* (n) tensors, src read */
                     size_t cap, size_t n);

/* Formats err as one line without newline, e.g.
 *   tensor 'fc1.weight': shape [256, 2591] expected [256, 2592]
 * Writes at most cap bytes including the NUL (cap 0 writes nothing); returns the full length,
 * so a return >= cap means it was cut short. */
size_t tq_st_error_message(char *buf,               /* (cap) out, or NULL with cap 0 */
                           const tq_st_error *err,  /* scalar */
                           size_t cap);

/* ---- __metadata__ (string -> string) ---------------------------------------------------- */

/* One metadata entry: key non-empty, keys unique, both UTF-8 and NUL-terminated. */
typedef struct tq_st_meta {
    const char *key;
    const char *value;
} tq_st_meta;

/* As tq_st_save_size / tq_st_save, with a "__metadata__" object first in the header holding
 * the n_meta entries in the given order (n_meta 0: no __metadata__, the plain functions'
 * output). TQ_ERR_ARG for invalid metadata (err says why). */
tq_status tq_st_save_meta_size(size_t *size,             /* out */
                               tq_st_error *err,         /* out, or NULL */
                               const tq_st_tensor *spec, /* (n) */
                               const tq_st_meta *meta,   /* (n_meta) */
                               size_t n, size_t n_meta);
tq_status tq_st_save_meta(uint8_t *buf,                  /* (cap) out */
                          size_t *written,               /* out */
                          tq_st_error *err,              /* out, or NULL */
                          const tq_st_tensor *spec,      /* (n) */
                          const tq_st_meta *meta,        /* (n_meta) */
                          size_t cap, size_t n, size_t n_meta);

/* Looks key up in the __metadata__ of a file that tq_st_parse accepted. *found = 0 when the
 * file has no such key (value ""), else the decoded value, NUL-terminated, in value.
 * TQ_ERR_SIZE if it does not fit cap bytes, TQ_ERR_FORMAT if the header cannot be read. */
tq_status tq_st_meta_get(char *value,           /* (cap) out */
                         int *found,            /* out */
                         const uint8_t *file,   /* (size) */
                         const char *key,
                         size_t cap, size_t size);

/* ---- the network (names and PyTorch layouts from tq_net_tensors()) ---------------------- */

/* Fills spec[TQ_NET_N_TENSORS] in block order; dst/src point into the parameter blocks
 * (either may be NULL). */
void tq_st_net_spec(tq_st_tensor *spec,   /* (TQ_NET_N_TENSORS) out */
                    float *dst,           /* (TQ_NET_N_PARAMS) or NULL */
                    const float *src);    /* (TQ_NET_N_PARAMS) or NULL */

/* Loads a network file into params; on error params is untouched. */
tq_status tq_st_net_load(float *params,          /* (TQ_NET_N_PARAMS) out */
                         tq_st_error *err,       /* out, or NULL */
                         const uint8_t *file,    /* (size) */
                         size_t size);

/* Size of the network file: 8 + header + 4 * TQ_NET_N_PARAMS. */
size_t tq_st_net_save_size(void);

/* Size of the network file with metadata (0 for invalid metadata). */
size_t tq_st_net_save_meta_size(const tq_st_meta *meta, /* (n_meta) */
                                size_t n_meta);
/* The network file with metadata (see tq_st_save_meta). */
tq_status tq_st_net_save_meta(uint8_t *buf,           /* (cap) out */
                              size_t *written,        /* out */
                              tq_st_error *err,       /* out, or NULL */
                              const float *params,    /* (TQ_NET_N_PARAMS) */
                              const tq_st_meta *meta, /* (n_meta) */
                              size_t cap, size_t n_meta);

/* Writes the network file; TQ_ERR_SIZE if cap is too small, TQ_ERR_RANGE if a value is not
 * finite. */
tq_status tq_st_net_save(uint8_t *buf,           /* (cap) out */
                         size_t *written,        /* out */
                         tq_st_error *err,       /* out, or NULL */
                         const float *params,    /* (TQ_NET_N_PARAMS) */
                         size_t cap);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_SAFETENSORS_H */
