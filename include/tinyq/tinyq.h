/* tinyq — umbrella header: every public header of the portable core. Modules added later
 * put their header here too. */
#ifndef TINYQ_TINYQ_H
#define TINYQ_TINYQ_H

#include "tinyq/config.h"
#include "tinyq/status.h"
#include "tinyq/rng.h"
#include "tinyq/exec.h"

#include "tinyq/gemm.h"
#include "tinyq/conv.h"
#include "tinyq/dense.h"
#include "tinyq/act.h"
#include "tinyq/loss.h"
#include "tinyq/adam.h"
#include "tinyq/init.h"
#include "tinyq/net.h"
#include "tinyq/s8.h"
#include "tinyq/net_s8.h"
#include "tinyq/quant.h"
#include "tinyq/preprocess.h"
#include "tinyq/replay.h"
#include "tinyq/dqn.h"
#include "tinyq/checkpoint.h"
#include "tinyq/safetensors.h"

#include "tinyq/fixed.h"
#include "tinyq/nn_fx.h"
#include "tinyq/net_fx.h"

#endif /* TINYQ_TINYQ_H */
