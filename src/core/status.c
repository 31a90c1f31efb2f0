/* status.c - names of the status codes and the version of the linked library. */
#include "core.h"

/* Compile-time checks of what the rest of the library assumes. */
typedef char sf_version_number_matches[
    (SUBSFM_VERSION_NUMBER == SUBSFM_VERSION_MAJOR * 10000 + SUBSFM_VERSION_MINOR * 100 +
     SUBSFM_VERSION_PATCH) ? 1 : -1];

#define SF_STR2(x) #x
#define SF_STR(x) SF_STR2(x)

const char *subsfm_status_string(int status)
{
    switch (status) {
    case SUBSFM_OK: return "ok";
    case SUBSFM_ROTATION_ONLY:
        return "rotation only: the translation is too small to measure; rotations are valid, translations and depths are undetermined";
    case SUBSFM_NOT_CONVERGED:
        return "not converged: the iteration limit was reached; outputs hold the best iterate";
    case SUBSFM_ERR_NULL_POINTER: return "a required pointer argument is NULL";
    case SUBSFM_ERR_BAD_SIZE: return "a size (number of frames, points or similar) is out of range";
    case SUBSFM_ERR_BAD_OPTION: return "an option value is out of range";
    case SUBSFM_ERR_BAD_STRUCT_SIZE: return "a struct's size field is not one this library knows";
    case SUBSFM_ERR_WORKSPACE_TOO_SMALL: return "the workspace is smaller than the size query asked for";
    case SUBSFM_ERR_WORKSPACE_MISALIGNED: return "the workspace is not aligned to SUBSFM_WORKSPACE_ALIGNMENT bytes";
    case SUBSFM_ERR_SIZE_OVERFLOW: return "the requested sizes overflow size_t";
    case SUBSFM_ERR_NONFINITE: return "the input contains NaN or Inf";
    case SUBSFM_ERR_POINT_AT_INFINITY: return "a point is at infinity or behind a camera";
    case SUBSFM_ERR_DUPLICATE_POINTS: return "two tracks are the same point";
    case SUBSFM_ERR_NO_MOTION: return "the frames are identical: there is no motion to recover";
    case SUBSFM_ERR_DEGENERATE: return "degenerate geometry: the data do not determine the answer";
    case SUBSFM_ERR_RANK_DEFICIENT: return "a matrix that must have full rank is rank deficient";
    case SUBSFM_ERR_NO_CONVERGENCE: return "the iteration diverged or produced no usable estimate";
    case SUBSFM_ERR_LAPACK: return "a LAPACK routine reported a numerical failure";
    case SUBSFM_ERR_STREAM_FULL: return "the stream already holds its capacity of frames";
    case SUBSFM_ERR_STREAM_TOO_SHORT: return "the stream holds too few frames for this request";
    case SUBSFM_ERR_BAD_STATE: return "the state buffer was not initialised by this library or is corrupt";
    case SUBSFM_ERR_INTERNAL: return "internal error in subsfm (a bug: please report it)";
    default: return "unknown subsfm status";
    }
}

int subsfm_version_number(void) { return SUBSFM_VERSION_NUMBER; }

const char *subsfm_version_string(void)
{
    return SF_STR(SUBSFM_VERSION_MAJOR) "." SF_STR(SUBSFM_VERSION_MINOR) "." SF_STR(SUBSFM_VERSION_PATCH);
}
