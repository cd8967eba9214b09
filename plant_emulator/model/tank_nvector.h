/*
 * tank_nvector: faster kernels for the plant's short serial N_Vectors (10 states nonlinear, fewer linear),
 * installed into a SUNDIALS serial vector's operation table. Internal to the model library (tank_model.c).
 *
 * Why: with 10 elements the library's serial N_VLinearSum costs about 400 instructions a call (callgrind),
 * these about 170; CVODE (40 % of a SIL period's instructions) takes about 40 % fewer instructions with them.
 * These kernels do the same floating-point operations, element by element and in the same order, including
 * the serial library's special cases of N_VLinearSum (c(x + y) when a = b, c(x - y) when a = -b, ...), so
 * every result is bit for bit the library's: integration, golden telemetry and the SIL = HIL identity do not
 * change (tests/unit/plant_model/test_tank_nvector.c compares them with the library's on edge values).
 *
 * The vector stays a serial vector (N_VGetVectorID, NV_DATA_S, the dense linear solver and N_VClone keep
 * working; clones inherit the table). Operations not replaced stay the library's.
 */
#ifndef TANK_NVECTOR_H
#define TANK_NVECTOR_H

#include <sundials/sundials_nvector.h>

/* Replaces the hot operations of v's table (v: a serial vector from N_VNew_Serial, not NULL; its table is
 * its own, so only v and the clones made from it afterwards are affected). Returns 0, or -1 when v is not
 * a serial vector (nothing changed). */
int tank_nvector_use_fast_ops(N_Vector v);

#endif
