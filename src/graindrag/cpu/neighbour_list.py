"""The CPU engine's neighbour list: a part the engine holds (``CpuEngine.neighbours``).

A half list in CSR form (``row_ptr``, ``nbr``) with each listed pair's tangential
history beside it (``hist``), the compact list of the free particles near the floor
with theirs (``floor_idx``, ``floor_hist``), the reference positions of the last build
(``x_ref``, float32: enough to see a displacement of skin / 2), and the split of the
rows into one chunk per thread with the spill windows the pair kernel writes reactions
into (``kernels.forces``).  It rebuilds when asked (``rebuild``), re-sorting the
engine's particles in cell order every ``sort_every`` steps, and carries every history
over to the new list.
"""

from __future__ import annotations

import numpy as np

from graindrag.errors import CapacityError
from graindrag.kernels import forces as KF
from graindrag.kernels import neighbours as KN


def cell_grid(n: int, ymin: float, ymax: float, cutoff: float, lx: float, lz: float):
    """Cells of at least ``cutoff`` over the y range [ymin, ymax] of ``n`` particles in a
    box periodic in x and z: (y0, cx, cy, cz, ncx, ncy, ncz), at most 4 n + 1000 cells
    (a few particles far up make the cells coarser in y). Shared by both engines."""
    ncx = max(1, int(lx // cutoff))
    ncz = max(1, int(lz // cutoff))
    y0 = ymin - cutoff if n else 0.0
    y1 = ymax + cutoff if n else 1.0
    cy = cutoff
    ncy = max(1, int((y1 - y0) // cy) + 1)
    limit = 4 * n + 1000
    if ncx * ncy * ncz > limit:
        ncy = max(1, limit // (ncx * ncz))
        cy = (y1 - y0) / ncy * (1 + 1e-12)
    return y0, lx / ncx, cy, lz / ncz, ncx, ncy, ncz


class NeighbourList:
    """The CPU half list, its histories, the floor list and the thread split."""

    # arrays and counters a checkpoint saves (the engine's ``sim_`` keys)
    SAVED_ARRAYS = (
        "floor_idx",
        "floor_force",
        "floor_overlap",
        "floor_hist",
        "row_ptr",
        "nbr",
        "hist",
        "x_ref",
        "chunk_rows",
    )
    # a touching pair costs the pair loop about 4 times a listed pair apart (the
    # law against the distance test; measured on settled and pouring beds)
    TOUCH_WEIGHT = 3
    # partners expected per row at the first build (a dense packing of equal spheres
    # lists ~6 per row of a half list with a skin of 0.1 d; large bodies fit in the
    # 256 spare slots of a chunk or trigger a rescan)
    FIRST_ROW_GUESS = 8

    def __init__(
        self,
        n: int,
        box,
        skin_m: float,
        rmax_small: float,
        nthreads: int,
        sort_every: int,
        history_width: int = 3,
    ):
        self.n = n
        self.width = int(history_width)  # floats of history per contact (the model's)
        self.box = box
        self.skin = skin_m
        self.rmax_small = rmax_small
        self.nthreads = nthreads
        self.sort_every = sort_every
        self.row_ptr = np.zeros(n + 1, np.int64)
        self.nbr = np.zeros(0, np.uint32)
        self.hist = np.zeros((0, self.width))
        self.floor_idx = np.zeros(0, np.int64)  # particles near the floor (compact)
        self.floor_force = np.zeros((0, 3))
        self.floor_overlap = np.zeros(0)
        self.floor_hist = np.zeros((0, self.width))
        self.x_ref = np.zeros((0, 3), np.float32)
        self.chunk_rows = np.zeros(nthreads + 1, np.int64)
        self.last_sort_step = None
        self.n_builds = 0
        self.coord_scale = 0.0
        self.spill_f = None
        self.row_touch = np.zeros(n, np.int32)

    @property
    def cutoff(self) -> float:
        return 2 * self.rmax_small + self.skin

    def grid(self, x):
        ymin, ymax = (float(x[:, 1].min()), float(x[:, 1].max())) if self.n else (0.0, 1.0)
        return cell_grid(self.n, ymin, ymax, self.cutoff, self.box.length_x_m, self.box.length_z_m)

    def pairs(self):
        """(rows, cols): each listed pair once, in the engine's internal order."""
        return np.repeat(np.arange(self.n), np.diff(self.row_ptr)), self.nbr.astype(np.int64)

    def due(self, x) -> bool:
        """Whether a particle moved more than skin / 2 since the last build."""
        d2 = KN.max_displacement_sq(x, self.x_ref, self.nthreads)
        # x_ref is float32: allow for its rounding (relative 6e-8 of the coordinates)
        margin = 1.2e-7 * self.coord_scale
        return d2 > (0.5 * self.skin - margin) ** 2

    def rebuild(self, eng, step: int):
        """Wrap the engine's particles into the box, re-sort them in cell order when
        due (``eng.permute``), and build the list, carrying every history over."""
        lx, lz = self.box.length_x_m, self.box.length_z_m
        KN.wrap_periodic(eng.x, eng.image, lx, lz)
        y0, cx, cy, cz, ncx, ncy, ncz = self.grid(eng.x)
        cell_start, cell_atoms, _ = KN.bin_particles(
            eng.x, eng.large, y0, cx, cy, cz, ncx, ncy, ncz
        )
        old_of_new = np.arange(self.n, dtype=np.int64)
        new_floor_of_old = self.floor_idx
        sorted_now = False
        if self.last_sort_step is None or step - self.last_sort_step >= self.sort_every:
            # cell order (layer by layer in y, then z, then x): a row's partners lie in
            # the same and the next layer, a few monotonic streams through memory that
            # the hardware prefetcher follows (measured 15-20 % faster pair loop at
            # 141k-505k grains than 4 x 4-cell columns, and faster than Morton order)
            old_of_new = np.concatenate([cell_atoms, np.flatnonzero(eng.large)])
            eng.permute(old_of_new)
            new_of_old = np.empty(self.n, np.int64)
            new_of_old[old_of_new] = np.arange(self.n)
            new_floor_of_old = new_of_old[self.floor_idx]
            cell_start, cell_atoms, _ = KN.bin_particles(
                eng.x, eng.large, y0, cx, cy, cz, ncx, ncy, ncz
            )
            self.last_sort_step = step
            sorted_now = True
        self._rebuild_floor_list(eng, new_floor_of_old)
        large_ids = np.flatnonzero(eng.large).astype(np.int64)
        args = (
            eng.x,
            eng.radius,
            eng.large,
            large_ids,
            cell_start,
            cell_atoms,
            y0,
            cx,
            cy,
            cz,
            ncx,
            ncy,
            ncz,
            lx,
            lz,
            self.skin,
            self.rmax_small,
        )
        old = (old_of_new, self.row_ptr, self.nbr, self.hist)
        row_touch = np.empty(self.n, np.int32)
        # rows sized from the last list (the first build: FIRST_ROW_GUESS partners a
        # row); a chunk that ran out of room is scanned again with twice the slack.  One
        # builder for every build: a run compiles no second (count, then fill) path.
        guess = None if self.n_builds else self.FIRST_ROW_GUESS
        slack = 1.1
        built = self.build_one_pass(eng, args, old, row_touch, sorted_now, slack, guess)
        while built is None:
            slack *= 2.0
            if slack > 1e4:
                raise CapacityError("neighbour list: a thread's rows outgrew 1e4 x their estimate")
            built = self.build_one_pass(eng, args, old, row_touch, sorted_now, slack, guess)
        self.row_ptr, self.nbr, self.hist = built
        if self.x_ref.shape == eng.x.shape:  # enough to measure displacements of skin/2
            np.copyto(self.x_ref, eng.x, casting="same_kind")
        else:
            self.x_ref = eng.x.astype(np.float32)
        self.row_touch = row_touch  # (sleeping grains split the rows again by it)
        self._split_rows(eng, row_touch)
        self.coord_scale = float(max(eng.x.max(), -eng.x.min())) if self.n else 0.0
        self.n_builds += 1

    def _split_rows(self, eng, row_touch, row_skip=None):
        """The small particles' rows (the large ones come last) in one chunk per thread of
        about equal cost, a row costing its listed pairs + TOUCH_WEIGHT x its touching
        ones: in cell order the dense bottom of a bed has more touching pairs per listed
        pair than its loose top.  ``row_skip``: rows the pair loop does not visit (the
        sleeping grains', ``graindrag.sleep``), costing nothing."""
        n_small = self.n - int(np.count_nonzero(eng.large))
        if eng.large[:n_small].any():
            raise RuntimeError("internal order: large particles must follow the small ones")
        row_cost = np.diff(self.row_ptr[: n_small + 1]) + self.TOUCH_WEIGHT * row_touch[
            :n_small
        ].astype(np.int64)
        if row_skip is not None:
            row_cost[row_skip[:n_small] != 0] = 0
        cost = np.zeros(n_small + 1, np.int64)
        np.cumsum(row_cost, out=cost[1:])
        targets = np.linspace(0, cost[-1], self.nthreads + 1)
        chunk = np.searchsorted(cost, targets, side="left").astype(np.int64)
        chunk[0], chunk[-1] = 0, n_small
        self.chunk_rows = np.maximum.accumulate(chunk)
        self.size_spills()

    def split_awake_rows(self, eng, row_skip):
        """Split the rows again, the skipped ones (``row_skip``) costing nothing."""
        self._split_rows(eng, self.row_touch, row_skip)

    def size_spills(self):
        """Spill windows of the chunks for the current list (see ``kernels.forces``)."""
        self.spill_len = KF.spill_lengths(self.chunk_rows, self.row_ptr, self.nbr)
        w = int(self.spill_len.sum(axis=1).max()) if self.spill_len.size else 0
        nchunk = self.chunk_rows.shape[0] - 1
        if self.spill_f is None or self.spill_f.shape[:2] != (nchunk, w):
            self.spill_f = np.zeros((nchunk, w, 3))
            self.spill_t = np.zeros((nchunk, w, 3))

    def build_one_pass(self, eng, args, old, row_touch, sorted_now=True, slack=1.1, per_row=None):
        """Neighbour list in one scan, each thread's rows written into room sized from
        the last list, then moved to their place with their histories; None if some
        room was too small.

        Each particle is expected to have as many partners as its row had in the last
        list (``old[0]`` maps new indices to old ones); the threads' row ranges split
        that estimate evenly (in cell order the dense bottom of a bed and its sparse
        top have very different rows), and each gets ``slack`` x its estimate (10 %
        more by default) and 256 slots (as many more as the slack); ``per_row``: that
        many partners for every row instead (no last list)."""
        n, t = self.n, self.nthreads
        if per_row is not None:
            est = np.arange(n + 1, dtype=np.int64) * int(per_row)
        elif sorted_now:
            est = np.zeros(n + 1, np.int64)
            np.cumsum(np.diff(self.row_ptr)[old[0]], out=est[1:])
        else:  # same order as the last list
            est = self.row_ptr
        chunk_rows = np.searchsorted(est, np.linspace(0, est[-1], t + 1)).astype(np.int64)
        chunk_rows[0], chunk_rows[-1] = 0, n
        chunk_rows = np.maximum.accumulate(chunk_rows)
        room = (slack * np.diff(est[chunk_rows])).astype(np.int64) + int(256 * slack / 1.1)
        base = np.concatenate([[0], np.cumsum(room)])
        scratch = np.empty(int(base[-1]), np.uint32)
        row_len = np.empty(n, np.int64)
        used = KN.scan_neighbours_chunked(chunk_rows, base, row_len, scratch, *args)
        if np.any(used >= room):  # the last slot of a room is the kernel's scratch
            return None
        row_ptr = np.zeros(n + 1, np.int64)
        np.cumsum(row_len, out=row_ptr[1:])
        nnz = int(row_ptr[-1])
        nbr = np.empty(nnz, np.uint32)
        hist = np.empty((nnz, self.width))
        KN.place_rows(
            chunk_rows,
            base,
            row_ptr,
            scratch,
            nbr,
            hist,
            row_touch,
            eng.x,
            eng.radius,
            self.box.length_x_m,
            self.box.length_z_m,
            *old,
        )
        return row_ptr, nbr, hist

    def _rebuild_floor_list(self, eng, old_slots_new_index):
        """List the free particles within r + skin of the floor's highest position (0 for
        a fixed floor; a vibrated one rises to ``sim.floor_top_m``); carry their
        histories."""
        if not self.box.floor:
            return
        top = eng.sim.floor_top_m
        near = np.flatnonzero((eng.x[:, 1] < eng.radius + self.skin + top) & (eng.inv_mass > 0))
        slot = np.full(self.n, -1, np.int32)
        slot[old_slots_new_index] = np.arange(old_slots_new_index.shape[0], dtype=np.int32)
        s = slot[near]
        hist = np.zeros((near.shape[0], self.width))
        hist[s >= 0] = self.floor_hist[s[s >= 0]]
        self.floor_idx, self.floor_hist = near, hist
        self.floor_force = np.zeros((near.shape[0], 3))
        self.floor_overlap = np.zeros(near.shape[0])
