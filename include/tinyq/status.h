/* tinyq — status codes returned by every fallible call. */
#ifndef TINYQ_STATUS_H
#define TINYQ_STATUS_H

#ifdef __cplusplus
extern "C" {
#endif

/* TQ_OK is zero; every error is negative, so `if (st < 0)` tests for failure. */
typedef enum tq_status {
    TQ_OK = 0,
    TQ_ERR_ARG = -1,         /* invalid argument: null pointer, bad dimension, unknown action */
    TQ_ERR_SIZE = -2,        /* caller buffer too small for the result */
    TQ_ERR_FORMAT = -3,      /* malformed serialized data (header, JSON, layout) */
    TQ_ERR_RANGE = -4,       /* value outside its allowed range: non-finite, overflow */
    TQ_ERR_IO = -5,          /* host only: a file could not be read or written */
    TQ_ERR_NOMEM = -6,       /* host only: allocation at creation failed */
    TQ_ERR_BACKEND = -7,     /* host only: an external library (OSMesa, Box2D) failed */
    TQ_ERR_STATE = -8,       /* call out of order, e.g. step before reset */
    TQ_ERR_UNSUPPORTED = -9  /* valid request this build cannot serve */
} tq_status;

/* Short English description of a status; never NULL. */
const char *tq_status_str(tq_status st);

#ifdef __cplusplus
}
#endif

#endif /* TINYQ_STATUS_H */
