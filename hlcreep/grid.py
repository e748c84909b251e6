"""Finite-volume meshes in stress, graded toward the yield thresholds |s| = sigma_c.

All lengths are in units of sigma_c.  Faces always include -L, -1, 0, +1, +L so
that theta(|s| - 1) is exact per cell and the delta at s = 0 is re-injected
into the two cells that touch it.  The mesh is mirror-symmetric, so those two
cells have equal widths and the re-injection is stress-neutral.
"""

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from .kernels.mesh import geometric_widths

_GAUSS4 = np.polynomial.legendre.leggauss(4)

#: a mesh is never built beyond this many cells, whatever the caller's budget: the
#: widths are generated cell by cell, and an s_d of 1e-9 once asked for ~1e10 of them
#: (minutes in the loop, then out of memory)
HARD_MAX_CELLS = 20_000_000


class MeshTooLarge(ValueError):
    """A mesh would have more cells than allowed (raised before any is built)."""

    def __init__(self, message, n_cells):
        super().__init__(message)
        self.n_cells = n_cells


def _ramp_cells(h0, ratio, cap, length):
    """Cells of widths h0, h0 r, h0 r^2, ... (capped at ``cap``) that cover ``length``."""
    if length <= 0.0:
        return 0.0
    lr = math.log(ratio)
    if cap > h0:
        n_ramp = math.ceil(math.log(cap / h0) / lr)
        ramp = h0 * math.expm1(n_ramp * lr) / (ratio - 1.0)
    else:
        n_ramp, ramp, cap = 0, 0.0, h0
    if ramp >= length:
        return math.ceil(math.log1p(length * (ratio - 1.0) / h0) / lr)
    return n_ramp + math.ceil((length - ramp) / cap)


def segment_cells(length, h_end, ratio, h_cap, h_start=None, near=None, h_far=None):
    """Number of cells :func:`_graded_segment` makes (to a few per cent), in O(1)."""
    if near is None or h_far is None or h_far <= h_cap:
        near, h_far = length, h_cap
    near = min(near, length)
    n = _ramp_cells(h_end, ratio, h_cap, near)
    if length > near:
        n += _ramp_cells(h_cap, ratio, h_far, length - near)
    if h_start is not None:
        # width of the cell at the start: the far width, the cap, or the last width
        # of a ramp from h_end that covers the segment before reaching the cap
        w0 = h_far if length > near else min(h_cap, (length * (ratio - 1.0) + h_end) / ratio)
        if h_start < w0:
            # a ramp from h_start up to w0 replaces the leading cells it covers
            n_r = math.ceil(math.log(w0 / h_start) / math.log(ratio))
            ramp = h_start * math.expm1(n_r * math.log(ratio)) / (ratio - 1.0)
            rest = length - ramp
            n = n_r + (_ramp_cells(h_end, ratio, h_cap, rest) if rest > 0 else 0)
    return int(n)


def graded_cells(L=15.0, h_min=2.0e-4, ratio=1.2, h_in=0.02, h_out=0.05, h_zero=None,
                 near=None, h_far=0.5):
    """Number of cells :meth:`Grid.graded` builds from these parameters, without
    building it (both sides; to within a few cells)."""
    inner = segment_cells(1.0, h_min, ratio, h_in, h_start=h_zero)
    outer = segment_cells(L - 1.0, h_min, ratio, h_out, near=near, h_far=h_far)
    return 2 * (inner + outer)


def _graded_segment(length, h_end, ratio, h_cap, h_start=None, near=None, h_far=None):
    """Widths of cells filling ``[0, length]`` from its *end*, grown geometrically.

    The first width (at the segment's end) is ``h_end``; widths grow by
    ``ratio`` per cell up to ``h_cap``.  Farther than ``near`` from the end they
    may grow again, up to ``h_far`` (the far field, where P is negligible).  If
    ``h_start`` is given, the widths also shrink geometrically toward the
    segment's start down to ``h_start``.  The widths are rescaled slightly so
    that they fill the segment exactly.  Returned ordered from start to end.
    """
    if near is None or h_far is None or h_far <= h_cap:
        near, h_far = length, h_cap
    widths = geometric_widths(float(length), float(h_end), float(ratio), float(h_cap),
                              float(near), float(h_far))  # start -> end
    if h_start is not None and h_start < widths[0]:
        # refine toward the start too: replace the leading cells by a geometric ramp
        ramp = []
        w = h_start
        while w < widths[0]:
            ramp.append(w)
            w *= ratio
        ramp = np.array(ramp)
        acc = 0.0
        k = 0
        while k < len(widths) and acc < ramp.sum():
            acc += widths[k]
            k += 1
        widths = np.concatenate([ramp, widths[k:]])
    return widths * (length / widths.sum())


@dataclass(frozen=True)
class Grid:
    """A mirror-symmetric graded finite-volume mesh of the local stress on [-L, L].

    The runs build their meshes themselves (:func:`hlcreep.run` takes the mesh
    keys ``L``, ``h_min``, ``ratio``, ``h_in``, ``h_out``, ...); a Grid is what
    they use, and :meth:`Grid.graded` builds one.

    Parameters
    ----------
    faces : numpy.ndarray
        The N + 1 cell faces, increasing, with faces on -L, -1, 0, 1, L.
    L, h_min, ratio, h_in, h_out, h_zero, near, h_far : float
        The parameters that built it (see :meth:`Grid.graded`).

    Attributes
    ----------
    x : numpy.ndarray
        The cell centres.
    h : numpy.ndarray
        The cell widths.
    theta : numpy.ndarray
        1.0 for the cells beyond the threshold (absolute stress above 1), else 0.0.
    n_cells : int
        The number of cells.

    Examples
    --------
    >>> from hlcreep import Grid
    >>> g = Grid.graded(h_min=1e-3, ratio=1.1, h_in=0.02, h_out=0.05)
    >>> float(g.faces[0]), float(g.faces[-1]), g.n_cells == g.h.size
    (-15.0, 15.0, True)
    """

    faces: np.ndarray
    L: float
    h_min: float
    ratio: float
    h_in: float
    h_out: float
    h_zero: float
    near: float
    h_far: float

    @cached_property
    def x(self):
        return 0.5 * (self.faces[1:] + self.faces[:-1])

    @cached_property
    def h(self):
        return np.diff(self.faces)

    @cached_property
    def theta(self):
        return (np.abs(self.x) > 1.0).astype(np.float64)

    @property
    def n_cells(self):
        return self.faces.size - 1

    @classmethod
    def graded(cls, L=15.0, h_min=2.0e-4, ratio=1.2, h_in=0.02, h_out=0.05, h_zero=None,
               near=None, h_far=0.5, max_cells=None):
        """Mesh graded geometrically toward |s| = 1 from both sides.

        h_min: width of the cells touching |s| = 1 (they must resolve the
        absorbing layer of width sqrt(alpha Gamma)); ratio: growth factor
        between neighbours (<= 1.3); h_in / h_out: caps inside |s| < 1 and in the
        near field outside |s| = 1 (up to a distance ``near``, default all of it);
        beyond ``near`` the widths grow again up to ``h_far``; h_zero: optional
        refinement toward the kink at s = 0.  The number of cells is computed first
        (:func:`graded_cells`); more than ``max_cells`` (default ``HARD_MAX_CELLS``)
        raises :class:`MeshTooLarge` before any is built.
        """
        for name, v in dict(L=L, h_min=h_min, ratio=ratio, h_in=h_in, h_out=h_out).items():
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"grid parameter {name} must be positive and finite, got {v!r}")
        if L <= 1.0:
            raise ValueError(f"L must exceed sigma_c = 1 (the domain must contain the sink), got {L!r}")
        if not 1.0 < ratio <= 1.5:
            raise ValueError(f"grid ratio must be in (1, 1.5], got {ratio!r}")
        if h_min > min(h_in, h_out):
            raise ValueError("h_min must not exceed h_in and h_out")
        if h_zero is not None and not (np.isfinite(h_zero) and h_zero > 0):
            raise ValueError(f"grid parameter h_zero must be positive and finite, got {h_zero!r}")
        limit = HARD_MAX_CELLS if max_cells is None else max_cells
        n = graded_cells(L, h_min, ratio, h_in, h_out, h_zero, near, h_far)
        if n > limit:
            raise MeshTooLarge(
                f"the mesh would have ~{n:.3g} cells (L = {L:g}, h_min = {h_min:.3g}, "
                f"h_in = {h_in:.3g}, h_out = {h_out:.3g}, ratio = {ratio:g}), more than "
                f"{limit:.3g}: widen the cells", n)
        # inside (0, 1): graded toward 1 (end), optionally toward 0 (start)
        inner = _graded_segment(1.0, h_min, ratio, h_in, h_start=h_zero)
        # outside (1, L): graded toward 1, i.e. reversed segment
        outer = _graded_segment(L - 1.0, h_min, ratio, h_out, near=near, h_far=h_far)[::-1]
        pos = np.concatenate([[0.0], np.cumsum(inner)])
        pos[-1] = 1.0
        pos = np.concatenate([pos, 1.0 + np.cumsum(outer)])
        pos[-1] = L
        faces = np.concatenate([-pos[:0:-1], pos])
        return cls(faces=faces, L=float(L), h_min=float(h_min), ratio=float(ratio),
                   h_in=float(h_in), h_out=float(h_out),
                   h_zero=float(h_zero) if h_zero is not None else float("nan"),
                   near=float(near) if near is not None else float(L - 1.0),
                   h_far=float(h_far) if near is not None else float(h_out))

    @classmethod
    def from_faces(cls, faces):
        """The mesh with these faces (a stored run's mesh, to continue it exactly)."""
        f = np.asarray(faces, dtype=np.float64)
        if f.ndim != 1 or f.size < 3 or not np.all(np.diff(f) > 0):
            raise ValueError("faces must be a strictly increasing array of at least 3 values")
        h = np.diff(f)
        L = float(max(-f[0], f[-1]))
        ratios = h[1:] / h[:-1]
        return cls(faces=f, L=L, h_min=float(h.min()), ratio=float(np.max(np.maximum(ratios, 1 / ratios))),
                   h_in=float(h[np.abs(0.5 * (f[1:] + f[:-1])) < 1.0].max(initial=h.min())),
                   h_out=float(h.max()), h_zero=float("nan"), near=L - 1.0, h_far=float(h.max()))

    def _half(self):
        """Widths of the segments (0, 1) and (1, L) of a mirror-symmetric mesh, the latter
        split at the first face at or beyond 1 + ``near``: (inner, near field, far field)."""
        f = self.faces
        n = f.size - 1
        if n % 2 or not np.allclose(f, -f[::-1], rtol=0.0, atol=1e-12 * self.L):
            raise ValueError("only a mirror-symmetric mesh (faces -L .. L) can be nested")
        pos = f[n // 2:]
        k = int(np.searchsorted(pos, 1.0))
        if not (0 < k < pos.size - 1 and pos[k] == 1.0):
            raise ValueError("the mesh has no face at sigma_c = 1")
        j = max(k + 1, min(int(np.searchsorted(pos, 1.0 + self.near - 1e-12 * self.L)),
                           pos.size - 1))
        h = np.diff(pos)
        return h[:k], h[k:j], h[j:]

    def _from_half(self, inner, near_field, far_field, **params):
        pos = np.concatenate([[0.0], np.cumsum(inner)])
        pos[-1] = 1.0
        pos = np.concatenate([pos, 1.0 + np.cumsum(np.concatenate([near_field, far_field]))])
        pos[-1] = self.L
        return replace(self, faces=np.concatenate([-pos[:0:-1], pos]), **params)

    def nestable(self, factor):
        """This mesh with the cells of (0, 1) and of the near field (1, 1 + near) a
        multiple of ``factor`` on each side, so that :meth:`coarsened` can merge them.

        Inside |s| < 1 the longest run of equal widths (the cap h_in) takes the few cells
        more, evenly spaced; in the near field its outermost cells, where the density is
        negligible, are halved.  The widths elsewhere are unchanged."""
        factor = int(factor)
        inner, near, far = self._half()

        def more(w, d, longest):
            if d == 0:
                return w
            if longest:
                breaks = np.flatnonzero(np.abs(np.diff(w)) > 1e-9 * w[1:])
                starts = np.concatenate([[0], breaks + 1])
                ends = np.concatenate([breaks + 1, [w.size]])
                k = int(np.argmax(ends - starts))
                a, b = starts[k], ends[k]
                if b - a >= 8 * factor:
                    return np.concatenate([w[:a], np.full(b - a + d, w[a:b].sum() / (b - a + d)),
                                           w[b:]])
            return np.concatenate([w[:w.size - d], np.repeat(w[w.size - d:] / 2.0, 2)])

        inner = more(inner, -inner.size % factor, True)
        near = more(near, -near.size % factor, False)
        # near names the face the near field ends at, which halved cells may have moved
        return self._from_half(inner, near, far, near=float(near.sum()))

    def coarsened(self, factor):
        """The mesh whose cells are ``factor`` consecutive cells of this one in (0, 1) and in
        the near field (1, 1 + near), on each side (every face of it is a face of this
        mesh): the coarse levels of a Richardson extrapolation, whose error expansion in the
        mesh scale then has the same coefficients on every level.  The far field beyond
        keeps its cells: the density there is negligible (near spans 12 decay lengths of
        the steady tail), and its cells merged eight at a time were 4 sigma_c wide, under
        which a steady flow to t = 1e4 (alpha 0.29, s_d 0.22, dsigma 0.29, mesh scale 0.33)
        reached the domain wall.  The merged cell counts must be multiples of ``factor``
        (:meth:`nestable`)."""
        factor = int(factor)
        if factor == 1:
            return self
        inner, near, far = self._half()
        if inner.size % factor or near.size % factor:
            raise ValueError(f"the segments' {inner.size} and {near.size} cells are not "
                             f"multiples of {factor}: make the mesh nestable first")
        inner = inner.reshape(-1, factor).sum(axis=1)
        near = near.reshape(-1, factor).sum(axis=1)
        return self._from_half(inner, near, far, h_min=float(min(inner.min(), near.min())),
                               ratio=float(self.ratio ** factor), h_in=factor * self.h_in,
                               h_out=factor * self.h_out, h_zero=factor * self.h_zero)

    def cell_average(self, density):
        """Cell averages of a density given as a callable P(s) (Gauss-Legendre, 4 points per cell)."""
        nodes, weights = _GAUSS4
        a, b = self.faces[:-1], self.faces[1:]
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        s = mid[:, None] + half[:, None] * nodes[None, :]
        vals = np.asarray(density(s), dtype=np.float64)
        return (vals * weights[None, :]).sum(axis=1) * 0.5
