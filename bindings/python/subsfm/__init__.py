"""subsfm: multi-frame structure-from-motion solvers (Python shim over the C library).

Arrays in, arrays out: every function takes numpy arrays (anything
numpy.ascontiguousarray turns into float64 of the documented shape) and
returns new numpy arrays. A C status that is an error raises subsfm.Error
carrying `.status` and the library's text."""
from ._lib import Error, ffi, lib, status_string
from ._checks import InputWarning

__version__ = ffi.string(lib.subsfm_version_string()).decode()
version_number = lib.subsfm_version_number()

# ---- eval (error measures and scene generators) ----
from .eval import (SmallBaselineScene, depth_error, normal_error, outliers, reprojection_rms,
                   rotation_error, rotation_error_mean, scene_small_baseline, translation_error,
                   vector_angle_error)

# ---- smallbase (paper 000) ----
from .smallbase import SmallBaselineResult, small_baseline  # noqa: E402,F401

# ---- projective (paper 001) ----
from .projective import (ProjectiveResult, ProjectiveStream, euclidean_fit, projective,
                         projective_invariant, scene_projective)

# ---- refine ----
from .refine import (Refinement, ProjectiveRefinement, projective_sigma_hat, refine,
                     reconstruct_projective, refine_projective,
                     triangulate_projective)  # noqa: E402,F401
