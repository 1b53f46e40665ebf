/* tinyq program — reading a network file (safetensors) into a parameter block, with the
 * message a command prints when it cannot. Host code. */
#ifndef TINYQ_NETFILE_H
#define TINYQ_NETFILE_H

#include <stddef.h>

#include "tinyq/status.h"

/* params (TQ_NET_N_PARAMS floats) <- the network in path (tq_st_net_load: strict, finite).
 * On failure params is untouched and err holds "PATH: reason" (errcap bytes). Returns TQ_OK,
 * TQ_ERR_IO, TQ_ERR_SIZE (file larger than any valid network file), TQ_ERR_NOMEM,
 * TQ_ERR_FORMAT or TQ_ERR_RANGE. */
tq_status tq_file_read_net(float *params, char *err, const char *path, size_t errcap);

#endif /* TINYQ_NETFILE_H */
