"""Diagnosis of track arrays for clearer errors: missing-data markers, pixel
coordinates where normalised ones are expected, likely transposed axes, and
hints added to the library's statuses. Python decides nothing the C library
decides: these checks only catch inputs no call could mean (a -1 marker, a
170-degree ray) and explain the statuses C returns."""
import warnings

import numpy

from ._lib import lib

# Normalised coordinates beyond this are rays more than 84 degrees off the
# optical axis (a 168-degree field of view): pixels, not K^-1 (u, v, 1).
PIXEL_LIMIT = 10.0


class InputWarning(UserWarning):
    """An input that is probably not what the caller meant (e.g. transposed
    axes); the call goes ahead."""


def _first_index(mask):
    return tuple(int(i) for i in numpy.argwhere(mask)[0])


def refuse_missing_markers(x, name, caller):
    """ValueError if an entry of the track array x (..., 2) is (-1, -1), the
    missing-data marker of several track formats (e.g. the VGG viff.xy)."""
    marks = numpy.all(x == -1.0, axis=-1)
    if marks.any():
        f, p = _first_index(marks)[:2]
        raise ValueError(
            "%s: %s[%d, %d] = (-1, -1) and %d entries like it look like missing-data markers: "
            "%s needs complete tracks. Keep the tracks seen in every frame of the window "
            "(subsfm.io.Tracks.window), or give calibrated refinement a visibility mask "
            "(subsfm.refine(..., visible=mask))." % (caller, name, f, p, int(marks.sum()) - 1,
                                                     caller))


def refuse_pixels(x, name, caller):
    """ValueError if most coordinates of x lie far outside the normalised
    range (the median |coordinate| above PIXEL_LIMIT: pixels; a few wild
    entries are left to the library, which refuses rays beyond 1e4)."""
    finite = numpy.abs(x[numpy.isfinite(x)])
    if finite.size and numpy.median(finite) > PIXEL_LIMIT:
        raise ValueError(
            "%s: %s looks like pixel coordinates (median |%s| %.4g; normalised coordinates beyond "
            "%g are rays over 84 degrees off axis): %s needs normalised coordinates "
            "K^-1 (u, v, 1); convert with subsfm.io.normalize(u, K)."
            % (caller, name, name, numpy.median(finite), PIXEL_LIMIT, caller))


def warn_if_transposed(x, name, caller, axes=("nf", "np")):
    """InputWarning when the track array has more frames than points (a window
    of frames is short; the (np, nf, 2) layout is a common slip)."""
    if x.ndim == 3 and x.shape[0] > x.shape[1]:
        warnings.warn(transposed_text(x, name, axes), InputWarning, stacklevel=3)


def transposed_text(x, name, axes=("nf", "np")):
    return ("%s has shape %s: %d frames of %d points; if its axes are (%s, %s, 2), pass "
            "%s.transpose(1, 0, 2)" % (name, x.shape, x.shape[0], x.shape[1], axes[1], axes[0],
                                       name))


def track_hint(x, name, axes=("nf", "np"), minimum=""):
    """A function of a status (for _lib.check) explaining a solver's error on
    the track array x."""
    def hint(status):
        if status == lib.SUBSFM_ERR_NONFINITE:
            bad = ~numpy.all(numpy.isfinite(x), axis=-1)
            if bad.any():
                f, p = _first_index(bad)[:2]
                return ("%s[%d, %d] is not finite (%d entries): the solver needs complete "
                        "tracks; missing entries belong out of the window "
                        "(subsfm.io.Tracks.window) or in refine(..., visible=mask)"
                        % (name, f, p, int(bad.sum())))
        if status == lib.SUBSFM_ERR_BAD_SIZE:
            text = "%s has %s = %d, %s = %d%s" % (name, axes[0], x.shape[0], axes[1], x.shape[1],
                                                   minimum)
            if x.shape[0] > x.shape[1]:
                text += "; " + transposed_text(x, name, axes)
            return text
        if status == lib.SUBSFM_ERR_DUPLICATE_POINTS:
            return "two columns of %s hold the same track" % name
        return ""
    return hint


def _status_texts(texts, otherwise=None):
    """A hint (for _lib.check) giving texts[status], else otherwise(status) or ""."""
    def hint(status):
        if status in texts:
            return texts[status]
        return otherwise(status) if otherwise else ""
    return hint


# The rules of subsfm_refine_solve_visible() behind its statuses.
visibility_hint = _status_texts({
    lib.SUBSFM_ERR_BAD_OPTION: "visible: every entry must be 0 or 1 and frame 0 must observe "
                               "every point (points are parameterised by their frame-0 depth; "
                               "or an option is out of range)",
    lib.SUBSFM_ERR_DEGENERATE: "with a visibility mask: every point must be observed in a frame "
                               "besides 0 and every frame besides 0 must observe at least 3 "
                               "points (or the geometry is degenerate)",
    lib.SUBSFM_ERR_BAD_SIZE: "visible: fewer observed residuals than unknowns",
    lib.SUBSFM_ERR_NONFINITE: "x is not finite where visible marks it observed",
})


def sb_visibility_hint(hint):
    """`hint` (a track_hint) with the mask rules of subsfm_sb_solve_visible()."""
    return _status_texts({
        lib.SUBSFM_ERR_BAD_OPTION: "visible: every entry must be 0 or 1 and frame 0 must observe "
                                   "every track (or an option is out of range)",
        lib.SUBSFM_ERR_DEGENERATE: "visible: fewer than %d tracks are observed in every frame "
                                   "(the first stage solves on them)" % lib.SUBSFM_SB_MIN_POINTS,
    }, hint)


def proj_visibility_hint(hint, vis):
    """`hint` (a track_hint) with the mask rules of subsfm_proj_solve_visible()
    behind its statuses (vis: the uint8 mask passed)."""
    return _status_texts({
        lib.SUBSFM_ERR_BAD_OPTION: "visible: every entry must be 0 or 1 (or an option is out of "
                                   "range: depths 'kinetic' and dual=True do not take a mask)",
        lib.SUBSFM_ERR_DEGENERATE: "visible: every image must see at least 6 of the tracks seen "
                                   "in 2 or more images (or the geometry is degenerate)",
        lib.SUBSFM_ERR_BAD_SIZE: "visible: d = 2 n_obs - 3 n_used - 11 m + 15 must be > 0 over "
                                 "the tracks seen in 2 or more images (too few observations for "
                                 "m = %d images)" % vis.shape[0],
        lib.SUBSFM_ERR_NONFINITE: "u is not finite where visible marks it observed",
    }, hint)


# The rules of subsfm_refine_projective_solve_visible() behind its statuses.
refine_projective_visibility_hint = _status_texts({
    lib.SUBSFM_ERR_BAD_OPTION: "visible: every entry must be 0 or 1 (or an option is out of "
                               "range)",
    lib.SUBSFM_ERR_DEGENERATE: "with a visibility mask: every point must be observed in at least "
                               "2 images and every image besides the first must observe at least "
                               "6 points (or the geometry is degenerate)",
    lib.SUBSFM_ERR_BAD_SIZE: "visible: fewer observed residuals 2 n_obs than unknowns "
                             "11 m - 15 + 3 n",
    lib.SUBSFM_ERR_NONFINITE: "u is not finite where visible marks it observed",
})


def sigma_hat_hint(m, n, vis):
    """The statuses of subsfm_proj_sigma_hat() explained."""
    def hint(status):
        if status == lib.SUBSFM_ERR_BAD_SIZE:
            what = ("over the observations of the tracks seen in 2 or more images"
                    if vis is not None else "= %d" % (2 * m * n - 3 * n - 11 * m + 15))
            return ("d = 2mn - 3n - 11m + 15 %s must be > 0 (m = %d images, n = %d points)"
                    % (what, m, n))
        if status == lib.SUBSFM_ERR_BAD_OPTION:
            return "visible: every entry must be 0 or 1"
        if status == lib.SUBSFM_ERR_POINT_AT_INFINITY:
            return "an observed point projects to infinity ((P_i X_j)_3 = 0)"
        return ""
    return hint
