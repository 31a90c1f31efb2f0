/*
 * eval.h - internal helpers of src/eval shared by its files.
 */
#ifndef SUBSFM_EVAL_H
#define SUBSFM_EVAL_H

#include "core/core.h"

/* Radians to degrees. */
#define SF_DEG_PER_RAD 57.295779513082320876798154814105
#define SF_RAD_PER_DEG 0.017453292519943295769236907684886

#endif /* SUBSFM_EVAL_H */
