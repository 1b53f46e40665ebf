/* tinyq — status strings. */
#include "tinyq/status.h"

const char *tq_status_str(tq_status st)
{
    switch (st) {
    case TQ_OK: return "ok";
    case TQ_ERR_ARG: return "invalid argument";
    case TQ_ERR_SIZE: return "buffer too small";
    case TQ_ERR_FORMAT: return "malformed data";
    case TQ_ERR_RANGE: return "value out of range";
    case TQ_ERR_IO: return "input/output error";
    case TQ_ERR_NOMEM: return "out of memory";
    case TQ_ERR_BACKEND: return "external library failed";
    case TQ_ERR_STATE: return "call out of order";
    case TQ_ERR_UNSUPPORTED: return "not supported by this build";
    }
    return "unknown status";
}
