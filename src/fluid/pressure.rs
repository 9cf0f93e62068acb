//! The pressure system of an exchange and its SPD solvers.
//!
//! System of an exchange over h (unknowns: all cells but the drained ones; the volume change
//! is already in p through the per-step undrained closure), in increment form d = p' - p:
//!   (c_i V_i / h) d_i + sum_j T_ij (d_i - d_j) = -sum_j T_ij (p_i - p_j),
//! T_ij = g_ij lambda_ij, lambda upwind by the current pressures (mean of both cells on a tie).
//! c_i V_i / h > 0 always, so the matrix is symmetric positive definite, sealed or drained.
//!
//! Solvers: preconditioned conjugate gradients (the default), warm-started from the last
//! increment, with a block-Jacobi preconditioner (exact dense solves of the triangle cells of
//! each pore, which T2T channels couple strongly; plain Jacobi for the merged model), or faer's sparse Cholesky with a fixed fill-reducing ordering and symbolic
//! reuse (an option: faer picks SIMD kernels by CPU features at run time, so its bits may
//! differ between CPU types).
//!
//! Determinism: the pattern is listed in a canonical order (diagonal, then channels in channel
//! order); assembly is per row (each row sums its channels in channel order) and per entry;
//! CG runs in a fixed order: its products, vector updates and sums run over fixed chunks of
//! `chunks::FLUID` rows (`crate::chunks`; serial below `PAR_MIN` unknowns, same values), each
//! chunk's sums in row order, the chunks' in chunk order; its start
//! vector (the previous increment) is part of the fluid state. Nothing here uses code chosen
//! by CPU features, and no sum depends on the thread count.

use super::network::{CellChannels, Network};
use crate::chunks;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholesky, factorize_symbolic_cholesky};
use faer::sparse::{Argsort, Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

/// Linear solver choice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinearSolver {
    /// faer sparse Cholesky; the symbolic factorisation is reused while the pattern is unchanged.
    Cholesky,
    /// Block-Jacobi-preconditioned conjugate gradients (`Blocks`; plain Jacobi without blocks):
    /// stop when ||r|| <= tol ||b||.
    Cg { tol: f64, max_iter: u32 },
}

impl Default for LinearSolver {
    fn default() -> Self {
        LinearSolver::Cg { tol: 1e-10, max_iter: 500 }
    }
}

impl LinearSolver {
    /// Name recorded in run.json: `cg` or `cholesky`.
    pub fn name(&self) -> &'static str {
        match self {
            LinearSolver::Cholesky => "cholesky",
            LinearSolver::Cg { .. } => "cg",
        }
    }
    /// True when the solver's bits may depend on the CPU type (faer's run-time SIMD dispatch).
    pub fn cpu_dependent(&self) -> bool {
        matches!(self, LinearSolver::Cholesky)
    }
}

/// sum_i a_i b_i over fixed chunks of `chunks::FLUID` rows (each summed serially in index
/// order), the chunk sums added in chunk order: the same bits on any thread count. The
/// solver's own loops fuse their sums into the passes they make (the same order); the tests
/// compare against this one.
#[cfg(test)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    chunks::sum(super::parallel(a.len()), chunks::FLUID, (a, b), |_, (x, y)| [serial_dot(x, y)])[0]
}

/// The structure of the exchange system of one network: unknown ids, each cell's channels and
/// the matrix pattern in row order. Depends only on the network and which cells are drained.
#[derive(Default)]
pub struct Structure {
    /// Identifies the network it was built for (remesh count, cells, channels).
    key: (u64, usize, usize),
    /// Unknown id of each cell (u32::MAX for a drained cell).
    pub uid: Vec<u32>,
    /// Cell of each unknown.
    pub rows: Vec<u32>,
    /// Channels of each cell in channel order, with the other cell of each.
    pub cells: CellChannels,
    /// Per entry of `cells`: whether its other cell is an unknown (so that the assembly needs
    /// no look-up of the other cell's `uid`).
    pub other_unknown: Vec<bool>,
    /// Off-diagonal pattern of the matrix in row order (CSR over unknowns): the unknown
    /// neighbours of each row, in the order of the row's channels.
    pub m_start: Vec<u32>,
    pub m_col: Vec<u32>,
    /// Blocks of the preconditioner: unknowns joined by T2T channels (the triangle cells of
    /// one pore, strongly coupled); empty for the merged model (Jacobi).
    pub blocks: Blocks,
    /// The pattern in the padded layout of the CG products, when its rows are irregular
    /// enough for it to pay (`padded_pattern`).
    pub padded: Option<PaddedPattern>,
}

/// Block-Jacobi structure: groups of unknowns solved exactly (dense Cholesky) inside the CG
/// preconditioner; every other unknown is a 1 x 1 block (Jacobi). Blocks are the connected
/// sets of unknowns joined by T2T channels (the triangle cells of one pore); a set larger than
/// `MAX_BLOCK` is cut into connected pieces of at most `MAX_BLOCK`, grown breadth-first over
/// its T2T channels (`split_large`). Members of a block ascending; blocks listed by size
/// class (2, 3, 4, more members), then by their smallest unknown (`Blocks::from_runs`).
#[derive(Clone, Debug, Default)]
pub struct Blocks {
    /// Members of each block (ascending), CSR `start`.
    pub start: Vec<u32>,
    pub members: Vec<u32>,
    /// Per block: the matrix entries inside it, (local row, local column, entry index into
    /// the row pattern), CSR `entry_start`.
    entry_start: Vec<u32>,
    entries: Vec<[u32; 3]>,
    /// Offset of each block's dense factor (n_b^2 values).
    fac_start: Vec<usize>,
    /// Per member (in `members` order), as an index inside its block: the first column of its
    /// row of the factor L that can be nonzero (its row's first entry in the block, or its own
    /// column), and the last row whose L entry in its column can be nonzero (the last member
    /// whose first column is at or before it, or itself). The Cholesky factor fills only inside
    /// this envelope (`cholesky_envelope`).
    env_first: Vec<u32>,
    env_last: Vec<u32>,
    /// Per unknown: its place in `members` (and so in the block solutions), u32::MAX outside
    /// the blocks; empty when there is no block.
    slot: Vec<u32>,
}

/// Largest block of the block-Jacobi preconditioner (unknowns). The pores that cracks join
/// reach 87-186 triangle cells in the triangle run of the reference specimen (wet_100), and a
/// block cut through a pore leaves its strong T2T coupling to the CG iterations (measured in
/// docs/performance.md, "Triangle cells: pores larger than the block limit"). A block of n
/// costs n^3 / 3 per solve to factor, n^2 per CG iteration, and n^2 f64 of scratch.
pub const MAX_BLOCK: usize = 256;

impl Blocks {
    fn build(net: &Network, uid: &[u32], m_start: &[u32], m_col: &[u32]) -> Blocks {
        let n = m_start.len() - 1;
        // the T2T channels between unknowns, in channel order
        let t2t: Vec<[u32; 2]> = net
            .channel_cells
            .iter()
            .zip(&net.channel_kind)
            .filter(|&(_, &kind)| kind == super::network::CHANNEL_T2T)
            .map(|(&[a, b], _)| [uid[a as usize], uid[b as usize]])
            .filter(|&[ua, ub]| ua != u32::MAX && ub != u32::MAX)
            .collect();
        if t2t.is_empty() {
            return Blocks::default();
        }
        let (set, sets) = super::network::union_labels(n, t2t.iter().map(|&[a, b]| (a, b)));
        // the unknowns of each set, ascending; the sets in the order of their smallest members
        let at = crate::csr::starts(sets, set.iter().map(|&s| s as usize));
        let mut fill = at.clone();
        let mut grouped = vec![0u32; n];
        for (i, &s) in set.iter().enumerate() {
            grouped[fill[s as usize] as usize] = i as u32;
            fill[s as usize] += 1;
        }
        let groups = (0..sets).map(|s| &grouped[at[s] as usize..at[s + 1] as usize]).filter(|g| g.len() >= 2);
        // the common case, without the adjacency that only a cut needs
        if groups.clone().all(|g| g.len() <= MAX_BLOCK) {
            return Blocks::from_runs(n, m_start, m_col, groups);
        }
        let runs = split_large(n, &t2t, groups);
        Blocks::from_runs(n, m_start, m_col, runs.iter().map(|r| &r[..]))
    }

    /// The blocks of the given runs of unknowns (each ascending, at least 2, the runs disjoint),
    /// with their entries in the row pattern `m_start` / `m_col` of n rows: the runs of 2
    /// members first, then those of 3, then 4, then the larger ones, each class in the order
    /// given. A block's arithmetic does not depend on its place, and in this order the size
    /// that picks the factor's and the solve's code changes at three places per pass, where in
    /// the order given it changed from block to block, a mispredicted branch per block that
    /// also kept the next block's divisions from starting beside this one's.
    fn from_runs<'a>(n: usize, m_start: &[u32], m_col: &[u32], runs: impl Iterator<Item = &'a [u32]>) -> Blocks {
        let mut runs: Vec<&[u32]> = runs.collect();
        // stable: the order given within a class
        runs.sort_by_key(|r| r.len().min(5));
        let mut b = Blocks { start: vec![0], entry_start: vec![0], fac_start: vec![0], ..Default::default() };
        let mut local = vec![u32::MAX; n];
        for run in runs {
            for (q, &i) in run.iter().enumerate() {
                local[i as usize] = q as u32;
                b.members.push(i);
            }
            for (q, &i) in run.iter().enumerate() {
                for e in m_start[i as usize]..m_start[i as usize + 1] {
                    let j = m_col[e as usize] as usize;
                    if local[j] != u32::MAX {
                        b.entries.push([q as u32, local[j], e]);
                    }
                }
            }
            for &i in run {
                local[i as usize] = u32::MAX;
            }
            let e0 = *b.entry_start.last().unwrap() as usize;
            b.env_first.extend(0..run.len() as u32);
            b.env_last.extend(0..run.len() as u32);
            let m0 = b.env_first.len() - run.len();
            let (first, last) = (&mut b.env_first[m0..], &mut b.env_last[m0..]);
            for &[q, lj, _] in &b.entries[e0..] {
                first[q as usize] = first[q as usize].min(lj);
            }
            // members in ascending order: the last row to reach a column writes it last
            for q in 0..run.len() {
                for c in first[q]..=q as u32 {
                    last[c as usize] = q as u32;
                }
            }
            b.start.push(b.members.len() as u32);
            b.entry_start.push(b.entries.len() as u32);
            let last = *b.fac_start.last().unwrap();
            b.fac_start.push(last + run.len() * run.len());
        }
        b.slot = crate::csr::positions(&b.members, n);
        b
    }

    /// Number of multi-member blocks.
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// True when there is no multi-member block.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Dense Cholesky factors of the blocks of A (diag, vals in the row pattern) into `fac`:
    /// per block L in the lower triangle and L^T in the upper (`block_solve`); a block that is
    /// not positive definite gets the square roots of its diagonal (Jacobi on it).
    fn factor(&self, diag: &[f64], vals: &[f64], fac: &mut Vec<f64>) {
        fac.clear();
        fac.resize(*self.fac_start.last().unwrap_or(&0), 0.0);
        let one = |k: usize, f: &mut [f64]| {
            let ids = &self.members[self.start[k] as usize..self.start[k + 1] as usize];
            let nb = ids.len();
            let entries = &self.entries[self.entry_start[k] as usize..self.entry_start[k + 1] as usize];
            let pd = match nb {
                2 => factor_small::<2>(ids, entries, diag, vals, f),
                3 => factor_small::<3>(ids, entries, diag, vals, f),
                4 => factor_small::<4>(ids, entries, diag, vals, f),
                _ => {
                    fill_block(nb, ids, entries, diag, vals, f);
                    let m = self.start[k] as usize..self.start[k + 1] as usize;
                    cholesky_envelope(nb, &self.env_first[m.clone()], &self.env_last[m], f)
                }
            };
            if pd && nb <= 4 {
                // `factor_small` wrote L^T as well
                return;
            }
            if !pd {
                // not positive definite (cannot happen for an SPD A): fall back to the diagonal
                for q in 0..nb * nb {
                    f[q] = 0.0;
                }
                for q in 0..nb {
                    f[q * nb + q] = diag[ids[q] as usize].sqrt();
                }
            }
            // L^T into the upper triangle, so that the back substitution reads rows (past a
            // column's envelope, L and A are +0.0 there, which `f` already holds; after the
            // diagonal fallback all of it is +0.0)
            let last = &self.env_last[self.start[k] as usize..self.start[k + 1] as usize];
            for i in 0..nb {
                for q in i + 1..last[i] as usize + 1 {
                    f[i * nb + q] = f[q * nb + i];
                }
            }
        };
        // in the groups of `solve_blocks` (with triangle cells a task per block was 11.6k
        // tasks of 0.2 us on average, too many to mark in a profile; the two ran alike)
        self.in_groups("block_factor", fac, |k| self.fac_start[k], one);
    }

    /// `per_block(k, the slice of block k)` for every block, in fixed groups of `BLOCK_GROUP`
    /// consecutive blocks (in parallel on large systems), each group marked `name` in a
    /// profile; block k's slice of `data` is `at(k)..at(k + 1)` (`at(0)` = 0). Each block is
    /// computed alone, so the results do not depend on the grouping.
    fn in_groups(&self, name: &'static str, data: &mut [f64], at: impl Fn(usize) -> usize + Sync, per_block: impl Fn(usize, &mut [f64]) + Sync) {
        let mut groups: Vec<(std::ops::Range<usize>, &mut [f64])> = Vec::with_capacity(self.len().div_ceil(BLOCK_GROUP));
        let mut rest: &mut [f64] = data;
        for k0 in (0..self.len()).step_by(BLOCK_GROUP) {
            let k1 = (k0 + BLOCK_GROUP).min(self.len());
            let (h, t) = rest.split_at_mut(at(k1) - at(k0));
            groups.push((k0..k1, h));
            rest = t;
        }
        chunks::map_pieces(super::parallel(self.members.len()), groups, |g, (blocks, piece)| {
            let _span = crate::spans::chunk(name, g);
            let base = at(blocks.start);
            for k in blocks {
                per_block(k, &mut piece[at(k) - base..at(k + 1) - base]);
            }
        });
    }

    /// y = A_BB^-1 r_B for every block B, the blocks' solutions side by side in block order
    /// (`start`; `slot` maps an unknown to its place), solved in fixed groups of `BLOCK_GROUP`
    /// blocks (in parallel on large systems; each block's arithmetic is the same in any
    /// grouping). The common small blocks run the same operations with the size a constant
    /// (`solve_small`), which the compiler can unroll.
    fn solve_blocks(&self, fac: &[f64], r: &[f64], y: &mut Vec<f64>) {
        let solve = |k: usize, y: &mut [f64]| {
            let ids = &self.members[self.start[k] as usize..self.start[k + 1] as usize];
            let f = &fac[self.fac_start[k]..self.fac_start[k + 1]];
            match ids.len() {
                2 => solve_small::<2>(ids, f, r, y),
                3 => solve_small::<3>(ids, f, r, y),
                4 => solve_small::<4>(ids, f, r, y),
                nb => {
                    for (yq, &i) in y.iter_mut().zip(ids) {
                        *yq = r[i as usize];
                    }
                    let m = self.start[k] as usize..self.start[k + 1] as usize;
                    block_solve_envelope(nb, &self.env_first[m.clone()], &self.env_last[m], f, y)
                }
            }
        };
        y.resize(self.members.len(), 0.0);
        self.in_groups("block_solve", y, |k| self.start[k] as usize, solve);
    }

    /// The block preconditioner on z (which holds the Jacobi values r / d): z_B = A_BB^-1 r_B
    /// for every block, the other unknowns untouched; returns r.z, summed over the fixed chunks
    /// of `chunks::FLUID` rows in row order and chunk order (as `dot`). The block solutions are
    /// written to their unknowns in the same chunked pass that sums r.z.
    fn apply(&self, fac: &[f64], r: &[f64], z: &mut [f64], y: &mut Vec<f64>) -> f64 {
        self.solve_blocks(fac, r, y);
        let (y, slot) = (&y[..], &self.slot[..]);
        chunks::sum(super::parallel(z.len()), chunks::FLUID, z, |k, zc| {
            let _span = crate::spans::chunk("block_apply", k);
            let r0 = k * chunks::FLUID;
            let m = zc.len();
            let last = y.len() - 1;
            for (zi, &q) in zc.iter_mut().zip(&slot[r0..r0 + m]) {
                // a select, not a branch: members and other unknowns interleave
                let yq = y[(q as usize).min(last)];
                *zi = if q != u32::MAX { yq } else { *zi };
            }
            // r.z in its own loop (the same sum in the same order): summed in the loop above,
            // the compiler kept the sum on the stack, a store and a load on its chain per row
            [serial_dot(&r[r0..r0 + m], zc)]
        })[0]
    }
}

/// The runs of `groups`: whole, disjoint connected components of the unknowns over the
/// `pairs` (each ascending, listed by their smallest member). A group of at most `MAX_BLOCK` is
/// one run as it is. A larger one is cut into connected runs: each grows breadth-first over the
/// pairs (neighbours in pair order) from the group's smallest unknown not yet in a run, through
/// unknowns not yet in a run, until it has `MAX_BLOCK` members or cannot grow; a run of one
/// unknown is left out (Jacobi on it). Each run ascending; runs listed by their smallest member.
fn split_large<'a>(n: usize, pairs: &[[u32; 2]], groups: impl Iterator<Item = &'a [u32]>) -> Vec<Vec<u32>> {
    let (start, col, _) = crate::csr::symmetric(n, pairs);
    // every unknown is in at most one group, so one flag per unknown serves all groups
    let mut taken = vec![false; n];
    let mut run: Vec<u32> = Vec::new();
    let mut runs: Vec<Vec<u32>> = Vec::new();
    for g in groups {
        if g.len() <= MAX_BLOCK {
            runs.push(g.to_vec());
            continue;
        }
        for &seed in g {
            if taken[seed as usize] {
                continue;
            }
            run.clear();
            run.push(seed);
            taken[seed as usize] = true;
            let mut head = 0;
            'grow: while head < run.len() {
                let i = run[head] as usize;
                head += 1;
                for &j in &col[start[i] as usize..start[i + 1] as usize] {
                    if run.len() == MAX_BLOCK {
                        break 'grow;
                    }
                    if !taken[j as usize] {
                        taken[j as usize] = true;
                        run.push(j);
                    }
                }
            }
            if run.len() >= 2 {
                let mut r = run.clone();
                r.sort_unstable();
                runs.push(r);
            }
        }
    }
    runs.sort_unstable_by_key(|r| r[0]);
    runs
}

/// In place: the lower triangle L with A = L L^T of a dense nb x nb block (row-major, column
/// by column); false (f partly overwritten) when A is not positive definite.
#[inline(always)]
fn cholesky(nb: usize, f: &mut [f64]) -> bool {
    for j in 0..nb {
        let mut d = f[j * nb + j];
        for q in 0..j {
            d -= f[j * nb + q] * f[j * nb + q];
        }
        if !(d > 0.0) {
            return false;
        }
        let ljj = d.sqrt();
        f[j * nb + j] = ljj;
        for i in j + 1..nb {
            let mut s = f[i * nb + j];
            for q in 0..j {
                s -= f[i * nb + q] * f[j * nb + q];
            }
            f[i * nb + j] = s / ljj;
        }
    }
    true
}

/// Forward and back substitution with a dense factor (row-major, nb x nb, A = L L^T; L in the
/// lower triangle and its transpose in the upper, so both passes read rows): y = A^-1 y in place.
#[inline(always)]
fn block_solve(nb: usize, f: &[f64], y: &mut [f64]) {
    for i in 0..nb {
        let mut s = y[i];
        for q in 0..i {
            s -= f[i * nb + q] * y[q];
        }
        y[i] = s / f[i * nb + i];
    }
    for i in (0..nb).rev() {
        let mut s = y[i];
        // L_qi = (L^T)_iq
        for q in i + 1..nb {
            s -= f[i * nb + q] * y[q];
        }
        y[i] = s / f[i * nb + i];
    }
}

/// A_BB of a block of nb members `ids` into the zeroed `f` (row-major): the diagonal, then the
/// block's `entries` (local row, local column, entry of `vals`) subtracted.
#[inline(always)]
fn fill_block(nb: usize, ids: &[u32], entries: &[[u32; 3]], diag: &[f64], vals: &[f64], f: &mut [f64]) {
    for q in 0..nb {
        f[q * nb + q] = diag[ids[q] as usize];
    }
    for &[li, lj, e] in entries {
        f[li as usize * nb + lj as usize] -= vals[e as usize];
    }
}

/// One block of `Blocks::factor` with N members (a constant, for the compiler to unroll): A_BB
/// from the diagonal and the block's `entries` into the zeroed `f`, its dense `cholesky`, and
/// L^T into the whole upper triangle. The same bits as the general path, whose transpose stops
/// at each column's envelope: past it L is +0.0 (the dense loops make +0.0 there from +0.0
/// entries), and so is the upper triangle, since the pattern is symmetric (an entry (i, q)
/// past column i's envelope would have its (q, i) inside it). False when A_BB is not positive
/// definite.
#[inline(always)]
fn factor_small<const N: usize>(ids: &[u32], entries: &[[u32; 3]], diag: &[f64], vals: &[f64], f: &mut [f64]) -> bool {
    let (ids, f): (&[u32; N], &mut [f64]) = (ids.try_into().unwrap(), &mut f[..N * N]);
    fill_block(N, ids, entries, diag, vals, f);
    if !cholesky(N, f) {
        return false;
    }
    for i in 0..N {
        for q in i + 1..N {
            f[i * N + q] = f[q * N + i];
        }
    }
    true
}

/// `block_solve` of one block with N members (a constant, for the compiler to unroll; the same
/// operations): y = A_BB^-1 r_B, gathered from `r` by the members `ids`.
#[inline(always)]
fn solve_small<const N: usize>(ids: &[u32], f: &[f64], r: &[f64], y: &mut [f64]) {
    let (ids, f, y): (&[u32; N], &[f64], &mut [f64; N]) = (ids.try_into().unwrap(), &f[..N * N], (&mut y[..N]).try_into().unwrap());
    for q in 0..N {
        y[q] = r[ids[q] as usize];
    }
    block_solve(N, f, y);
}

/// `cholesky` inside the envelope `first` / `last` (`Blocks::env_first`, `env_last`): the
/// same values bit for bit. Outside the envelope L is +0.0, and every term the dense loops add
/// there is a product with a +0.0 factor, so +-0.0; the sums they would enter start from an
/// entry of A, which is never -0.0 (`factor` writes +0.0 - a), and such a sum is never -0.0,
/// so a +-0.0 term leaves it as it is. Those terms are skipped: a block of n members joined
/// along a crack costs about n b^2 instead of n^3 / 3 (b the envelope's width; 54 thousand
/// against 1.9 million multiply-adds over all blocks of wet_100's triangle run at step 20,000).
/// For finite values.
fn cholesky_envelope(nb: usize, first: &[u32], last: &[u32], f: &mut [f64]) -> bool {
    for j in 0..nb {
        let fj = first[j] as usize;
        let mut d = f[j * nb + j];
        for q in fj..j {
            d -= f[j * nb + q] * f[j * nb + q];
        }
        if !(d > 0.0) {
            return false;
        }
        let ljj = d.sqrt();
        f[j * nb + j] = ljj;
        // the rows past last[j] start after column j: their L_ij is +0.0 and stays so
        for i in j + 1..=last[j] as usize {
            let fi = first[i] as usize;
            if j < fi {
                continue;
            }
            let mut s = f[i * nb + j];
            for q in fi.max(fj)..j {
                s -= f[i * nb + q] * f[j * nb + q];
            }
            f[i * nb + j] = s / ljj;
        }
    }
    true
}

/// `block_solve` with a factor made by `cholesky_envelope`: the same values bit for bit (for
/// finite values). Here a sum starts from y, which may be -0.0, and a +-0.0 term can turn a
/// -0.0 into +0.0; so when a row's sum is zero where the skipped terms would enter (before the
/// envelope in the forward pass, after it in the backward one), they are added as the dense
/// loop adds them.
#[inline(always)]
fn block_solve_envelope(nb: usize, first: &[u32], last: &[u32], f: &[f64], y: &mut [f64]) {
    for i in 0..nb {
        let fi = first[i] as usize;
        let mut s = y[i];
        if s == 0.0 {
            for q in 0..fi {
                s -= f[i * nb + q] * y[q];
            }
        }
        for q in fi..i {
            s -= f[i * nb + q] * y[q];
        }
        y[i] = s / f[i * nb + i];
    }
    for i in (0..nb).rev() {
        let li = last[i] as usize;
        let mut s = y[i];
        // L_qi = (L^T)_iq
        for q in i + 1..=li {
            s -= f[i * nb + q] * y[q];
        }
        if s == 0.0 {
            for q in li + 1..nb {
                s -= f[i * nb + q] * y[q];
            }
        }
        y[i] = s / f[i * nb + i];
    }
}

/// Blocks per parallel piece of the block preconditioner's solve.
const BLOCK_GROUP: usize = 256;

impl Structure {
    /// Rebuilds the structure when the network (identified by `remeshes` and its sizes) changed.
    pub fn ensure(&mut self, net: &Network, remeshes: u64, drained: &[bool]) {
        let key = (remeshes, net.n_cells(), net.n_channels());
        if key == self.key && self.uid.len() == net.n_cells() {
            return;
        }
        self.key = key;
        let nc = net.n_cells();
        self.uid.clear();
        self.rows.clear();
        for c in 0..nc {
            if drained[c] {
                self.uid.push(u32::MAX);
            } else {
                self.uid.push(self.rows.len() as u32);
                self.rows.push(c as u32);
            }
        }
        self.cells = CellChannels::of(net);
        self.other_unknown = self.cells.other.iter().map(|&o| self.uid[o as usize] != u32::MAX).collect();
        self.m_start.clear();
        self.m_col.clear();
        self.m_start.push(0);
        for &c in &self.rows {
            let c = c as usize;
            for (_, o) in self.cells.of_cell(c) {
                let u = self.uid[o];
                if u != u32::MAX {
                    self.m_col.push(u);
                }
            }
            self.m_start.push(self.m_col.len() as u32);
        }
        self.blocks = Blocks::build(net, &self.uid, &self.m_start, &self.m_col);
        self.padded = padded_pattern(&self.m_start, &self.m_col);
    }
}

/// The values of an exchange system: A = diag - (off-diagonal `vals` in the pattern of
/// `Structure::m_start` / `m_col`), right-hand side b.
#[derive(Default)]
pub struct System {
    pub diag: Vec<f64>,
    pub b: Vec<f64>,
    /// The off-diagonal values in CSR order (empty when `assemble` left them out).
    pub vals: Vec<f64>,
    /// `vals` again in the layout of `Structure::padded` (empty without one).
    pub padded: PaddedValues,
}

/// Assembles the exchange system: `coef[c]` = [c_c V_c / h (m^3/(Pa s)), lambda_c (1/(Pa s)),
/// p_c (Pa, the current pressure)], `g` the channel conductances (m^4, per channel: the
/// network's cubic-law ones, or those with the channel-inertia correction of
/// `inertia::forchheimer_factor`). Per row: the channel transmissibilities T = g lambda_upwind
/// in channel order (diagonal, right-hand side, and the off-diagonal entries of unknown
/// neighbours in pattern order). A neighbour's mobility and pressure sit side by side in
/// `coef`, one cache line for the two.
///
/// For a CG solve with a padded layout and no blocks, the CSR values (`sys.vals`) are not
/// written (`reads_csr`: they are left empty, and [`SpdSolver::solve_rows`] makes them from the
/// padded layout only if the solve falls back to Cholesky); a store per entry and a pass over
/// memory saved in every exchange of the merged-cell model.
#[inline(never)]
pub fn assemble(g: &[f64], st: &Structure, coef: &[[f64; 3]], sys: &mut System, solver: LinearSolver) {
    let n = st.rows.len();
    let csr = reads_csr(st, solver);
    sys.diag.resize(n, 0.0);
    sys.b.resize(n, 0.0);
    sys.vals.resize(if csr { st.m_col.len() } else { 0 }, 0.0);
    // pw = 0: no padded layout
    let (pw, ts): (usize, &[u32]) = st.padded.as_ref().map_or((0, &[]), |p| (p.width, &p.tail_start[..]));
    sys.padded.head.resize(n * pw, 0.0);
    sys.padded.tail.resize(st.padded.as_ref().map_or(0, |p| p.tail.len()), 0.0);
    let cc = &st.cells;
    // row i: its diagonal and right-hand side; its entries into `vals` (the CSR row), `head`
    // (its `pw` slots, +0.0 in the pads) and `tail` (the entries past the first `pw`)
    let row = |i: usize, vals: &mut [f64], head: &mut [f64], tail: &mut [f64]| -> (f64, f64) {
        let c = st.rows[i] as usize;
        let [cv, lc, pc] = coef[c];
        let (mut d, mut b) = (cv, 0.0);
        let mut q = 0;
        head.fill(0.0);
        let (e0, e1) = (cc.start[c] as usize, cc.start[c + 1] as usize);
        for ((&k, &o), &unknown) in cc.channel[e0..e1].iter().zip(&cc.other[e0..e1]).zip(&st.other_unknown[e0..e1]) {
            let [_, lo, po] = coef[o as usize];
            // upwind mobility as selects, not branches (which side is upwind is a coin toss)
            let tie = 0.5 * (lc + lo);
            let lam = if pc > po { lc } else { tie };
            let lam = if po > pc { lo } else { lam };
            let t = g[k as usize] * lam;
            d += t;
            b -= t * (pc - po);
            if unknown {
                if csr {
                    vals[q] = t;
                }
                if pw > 0 {
                    if q < pw {
                        head[q] = t;
                    } else {
                        tail[q - pw] = t;
                    }
                }
                q += 1;
            }
        }
        (d, b)
    };
    // rows in fixed chunks; each chunk writes its rows' entries of `vals`, `head` and `tail`
    let tail_at = |i: usize| if pw > 0 { ts[i] as usize } else { 0 };
    let chunk = |k: usize, (d, b, vals, head, tail): (&mut [f64], &mut [f64], &mut [f64], &mut [f64], &mut [f64])| {
        let _span = crate::spans::chunk("fluid_assembly", k);
        let (r0, m) = (k * chunks::FLUID, d.len());
        let (base, tbase) = (st.m_start[r0] as usize, tail_at(r0));
        let head = &mut head[..m * pw];
        for q in 0..m {
            let i = r0 + q;
            let (s, e) = if csr { (st.m_start[i] as usize - base, st.m_start[i + 1] as usize - base) } else { (0, 0) };
            let (t0, t1) = (tail_at(i) - tbase, tail_at(i + 1) - tbase);
            (d[q], b[q]) = row(i, &mut vals[s..e], &mut head[q * pw..(q + 1) * pw], &mut tail[t0..t1]);
        }
    };
    let n_chunks = n.div_ceil(chunks::FLUID);
    let row_at = |k: usize| (k * chunks::FLUID).min(n);
    let val_chunks = chunks::cut_at(&mut sys.vals, n_chunks, |k| if csr { st.m_start[row_at(k)] as usize } else { 0 });
    let head_chunks = chunks::cut_at(&mut sys.padded.head, n_chunks, |k| row_at(k) * pw);
    let tail_chunks = chunks::cut_at(&mut sys.padded.tail, n_chunks, |k| tail_at(row_at(k)));
    let pieces: Vec<_> = sys
        .diag
        .chunks_mut(chunks::FLUID)
        .zip(sys.b.chunks_mut(chunks::FLUID))
        .zip(val_chunks)
        .zip(head_chunks)
        .zip(tail_chunks)
        .map(|((((d, b), v), h), t)| (d, b, v, h, t))
        .collect();
    chunks::map_pieces(super::parallel(n), pieces, chunk);
}

/// Whether a solve of `solver` on the system of `st` reads its CSR values: Cholesky does, and
/// so do the CG's block factors and its products without a padded layout.
fn reads_csr(st: &Structure, solver: LinearSolver) -> bool {
    !matches!(solver, LinearSolver::Cg { .. }) || !st.blocks.is_empty() || st.padded.is_none()
}

/// A symmetric positive definite matrix in row form: A_ii = diag[i], A_ij = -vals[p] for the
/// entries p = start[i]..start[i + 1] with col[p] = j (both (i, j) and (j, i) are listed).
#[derive(Clone, Copy)]
pub struct SpdRows<'a> {
    pub start: &'a [u32],
    pub col: &'a [u32],
    pub vals: &'a [f64],
    pub diag: &'a [f64],
    /// Blocks of the CG preconditioner (None or empty: Jacobi).
    pub blocks: Option<&'a Blocks>,
    /// The off-diagonal entries again in the padded layout of the CG products (None: the
    /// products run over the CSR rows, with the same bits).
    pub padded: Option<Padded<'a>>,
}

impl SpdRows<'_> {
    /// The CSR values were left out (`assemble` for CG; the padded layout holds them).
    fn csr_left_out(&self) -> bool {
        self.vals.is_empty() && !self.col.is_empty()
    }
}

/// What a solve did.
#[derive(Clone, Copy, Debug, Default)]
pub struct SolveInfo {
    /// CG iterations (0 for Cholesky).
    pub iterations: u32,
    /// Relative residual ||b - A x|| / ||b|| (CG; 0 for Cholesky).
    pub residual: f64,
    /// True when a new symbolic factorisation was computed.
    pub new_symbolic: bool,
    /// True when CG missed its tolerance within max_iter and the system was solved by
    /// Cholesky instead (a deterministic decision: it depends only on the iteration count).
    pub fallback: bool,
}

/// Cached solver for SPD systems. Not part of the state: it only caches the symbolic
/// Cholesky factorisation of the last pattern (results do not depend on whether it was cached).
#[derive(Default)]
pub struct SpdSolver {
    /// The pattern of the cached factorisation (row starts and columns).
    start: Vec<u32>,
    col: Vec<u32>,
    chol: Option<(SymbolicSparseColMat<u32>, Argsort<u32>, SymbolicCholesky<u32>, Vec<f64>, Vec<u32>)>,
    work: CgWork,
    /// Number of symbolic factorisations computed so far.
    pub symbolic_count: u64,
}

impl SpdSolver {
    pub fn new() -> Self {
        Self::default()
    }

    /// Solve A x = b for A given as diagonal + off-diagonal pairs: A_ii = diag[i], and
    /// -offv[k] at (i, j) and (j, i) for off[k] = [i, j]. `x` holds the start vector on entry
    /// (CG) and the solution on exit.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(&mut self, n: usize, off: &[[u32; 2]], diag: &[f64], offv: &[f64], b: &[f64], x: &mut [f64], method: LinearSolver) -> SolveInfo {
        assert!(diag.len() == n && b.len() == n && x.len() == n && offv.len() == off.len());
        let (start, col, src) = crate::csr::symmetric(n, off);
        let vals: Vec<f64> = src.iter().map(|&k| offv[k as usize]).collect();
        self.solve_rows(SpdRows { start: &start, col: &col, vals: &vals, diag, blocks: None, padded: None }, b, x, method)
    }

    /// Solve A x = b (see `SpdRows`); `x` holds the start vector on entry (CG) and the
    /// solution on exit.
    /// `a.vals` may be empty when `a.padded` holds the values and `a.blocks` is empty (see
    /// [`assemble`]): the CSR values are then made from the padded layout for a Cholesky solve.
    pub fn solve_rows(&mut self, a: SpdRows, b: &[f64], x: &mut [f64], method: LinearSolver) -> SolveInfo {
        let n = a.diag.len();
        let no_csr = a.csr_left_out();
        assert!(b.len() == n && x.len() == n && a.start.len() == n + 1 && (a.col.len() == a.vals.len() || no_csr));
        // the block factors read the CSR values
        assert!(!no_csr || (a.padded.is_some() && a.blocks.is_none_or(|bk| bk.is_empty())), "CSR values left out without a padded layout, or with blocks");
        if n == 0 {
            return SolveInfo::default();
        }
        match method {
            LinearSolver::Cholesky => {
                let mut owned = Vec::new();
                self.solve_chol(with_csr(a, &mut owned), b, x)
            }
            LinearSolver::Cg { tol, max_iter } => {
                let info = self.solve_cg(a, b, x, tol, max_iter);
                if info.residual > tol {
                    let mut owned = Vec::new();
                    let a = with_csr(a, &mut owned);
                    let mut i2 = self.solve_chol(a, b, x);
                    i2.iterations = info.iterations;
                    i2.residual = info.residual;
                    i2.fallback = true;
                    return i2;
                }
                info
            }
        }
    }

    /// faer's sparse Cholesky, sequential (explicit `Par::Seq`, no process-wide setting); the
    /// symbolic factorisation is reused while the pattern is unchanged.
    #[inline(never)]
    fn solve_chol(&mut self, a: SpdRows, b: &[f64], x: &mut [f64]) -> SolveInfo {
        let n = a.diag.len();
        let mut info = SolveInfo::default();
        if self.chol.is_none() || self.start.as_slice() != a.start || self.col.as_slice() != a.col {
            self.start = a.start.to_vec();
            self.col = a.col.to_vec();
            // lower triangle: the diagonal, then (max, min) for every entry with col < row
            let mut idx: Vec<Pair<u32, u32>> = (0..n as u32).map(|i| Pair::new(i, i)).collect();
            let mut pick = Vec::new();
            for i in 0..n {
                for p in a.start[i] as usize..a.start[i + 1] as usize {
                    if (a.col[p] as usize) < i {
                        idx.push(Pair::new(i as u32, a.col[p]));
                        pick.push(p as u32);
                    }
                }
            }
            let (sym, argsort) = SymbolicSparseColMat::<u32>::try_new_from_indices(n, n, &idx).expect("pattern");
            let s = factorize_symbolic_cholesky(sym.as_ref(), Side::Lower, Default::default(), Default::default()).expect("symbolic Cholesky");
            let lvals = vec![0.0; s.len_val()];
            self.chol = Some((sym, argsort, s, lvals, pick));
            self.symbolic_count += 1;
            info.new_symbolic = true;
        }
        let (sym, argsort, s, lvals, pick) = self.chol.as_mut().unwrap();
        let mut vals = Vec::with_capacity(n + pick.len());
        vals.extend_from_slice(a.diag);
        vals.extend(pick.iter().map(|&p| -a.vals[p as usize]));
        let m = SparseColMat::<u32, f64>::new_from_argsort(sym.clone(), argsort, &vals).expect("values");
        let par = Par::Seq;
        let mut mem = MemBuffer::new(s.factorize_numeric_llt_scratch::<f64>(par, Default::default()).or(s.solve_in_place_scratch::<f64>(1, par)));
        let llt = s
            .factorize_numeric_llt::<f64>(lvals, m.as_ref(), Side::Lower, Default::default(), par, MemStack::new(&mut mem), Default::default())
            .expect("matrix not SPD");
        x.copy_from_slice(b);
        let rhs = MatMut::from_column_major_slice_mut(x, n, 1);
        LltRef::<u32, f64>::solve_in_place_with_conj(&llt, Conj::No, rhs, par, MemStack::new(&mut mem));
        info
    }

    /// Block-Jacobi-preconditioned CG from the start vector in `x`, to ||r|| <= tol ||b||.
    #[inline(never)]
    fn solve_cg(&mut self, a: SpdRows, b: &[f64], x: &mut [f64], tol: f64, max_iter: u32) -> SolveInfo {
        let n = a.diag.len();
        let SpdRows { vals, diag, blocks, .. } = a;
        let blocks = blocks.filter(|b| !b.is_empty());
        let w = &mut self.work;
        if let Some(bk) = blocks {
            bk.factor(diag, vals, &mut w.fac);
        }
        for v in [&mut w.dinv, &mut w.r, &mut w.z, &mut w.ap] {
            v.resize(n, 0.0);
        }
        // A p for the rows of one chunk, from the padded layout if there is one
        let padded = a.padded.map(|pm| {
            debug_assert!(pm.pattern.len() == n && pm.values.head.len() == n * pm.pattern.width);
            (pm, product_for(pm.pattern.width))
        });
        let product_rows = |v: &[f64], r0: usize, out: &mut [f64]| match padded {
            Some((pm, product)) => product(pm, diag, v, r0, out),
            None => csr_product_rows(&a, v, r0, out),
        };
        // the search direction has one more slot than rows, +0.0, which the pads of the
        // padded layout read; it holds the start vector for the first product
        w.p.resize(n + 1, 0.0);
        w.p[..n].copy_from_slice(x);
        w.p[n] = 0.0;
        let (fac, r, z, pdir, ap, yb) = (&w.fac[..], &mut w.r[..], &mut w.z[..], &mut w.p[..], &mut w.ap[..], &mut w.block_y);
        let par = super::parallel(n);
        const C: usize = chunks::FLUID;
        // Every loop below runs over the fixed chunks of C rows on the chunk's own slices (so
        // the sums stay in registers), each chunk's sums in row order, added in chunk order.
        // dinv = 1 / d; r = b - A x, z = r / d, p = z; sums r.z, r.r and b.b (as `dot`)
        let xs: &[f64] = pdir;
        let [mut rz, rr, bb] = chunks::sum(par, C, (&mut w.dinv[..], &mut *r, &mut *z), |k, (dc, rc, zc)| {
            let _span = crate::spans::chunk("cg_residual", k);
            let r0 = k * C;
            let bc = &b[r0..r0 + rc.len()];
            for (di, &d) in dc.iter_mut().zip(&diag[r0..r0 + rc.len()]) {
                *di = 1.0 / d;
            }
            product_rows(xs, r0, rc);
            let [rz, rr] = residual_rows(bc, dc, rc, zc);
            [rz, rr, serial_dot(bc, bc)]
        });
        let dinv = &w.dinv[..];
        if let Some(bk) = blocks {
            rz = bk.apply(fac, r, z, yb);
        }
        pdir[..n].copy_from_slice(z);
        let bn = bb.sqrt();
        let target = if bn > 0.0 { tol * bn } else { 0.0 };
        let mut it = 0;
        let mut rn = rr.sqrt();
        while rn > target && it < max_iter {
            // ap = A p; p.ap
            let ps: &[f64] = pdir;
            let pap = chunks::sum(par, C, &mut *ap, |k, apc| {
                let _span = crate::spans::chunk("cg_product", k);
                let r0 = k * C;
                product_rows(ps, r0, apc);
                [serial_dot(&ps[r0..r0 + apc.len()], apc)]
            })[0];
            if !(pap > 0.0) {
                break;
            }
            let alpha = rz / pap;
            // x += alpha p; r -= alpha ap; z = r / d; sums r.z and r.r
            let (aps, ps): (&[f64], &[f64]) = (ap, pdir);
            let [mut rz_new, rr] = chunks::sum(par, C, (&mut *x, &mut *r, &mut *z), |k, (xc, rc, zc)| {
                let _span = crate::spans::chunk("cg_update", k);
                let (r0, m) = (k * C, xc.len());
                step_rows(alpha, &ps[r0..r0 + m], &aps[r0..r0 + m], &dinv[r0..r0 + m], xc, rc, zc)
            });
            if let Some(bk) = blocks {
                rz_new = bk.apply(fac, r, z, yb);
            }
            let beta = rz_new / rz;
            rz = rz_new;
            let zs: &[f64] = z;
            chunks::map(par, C, &mut pdir[..n], |k, pc| {
                let _span = crate::spans::chunk("cg_direction", k);
                let (r0, m) = (k * C, pc.len());
                for (pi, &zi) in pc.iter_mut().zip(&zs[r0..r0 + m]) {
                    *pi = zi + beta * *pi;
                }
            });
            rn = rr.sqrt();
            it += 1;
        }
        SolveInfo { iterations: it, residual: if bn > 0.0 { rn / bn } else { rn }, new_symbolic: false, fallback: false }
    }
}

/// `out[q] = (A v)_(r0 + q)` for the rows of one chunk: d_i v_i - sum_p vals_p v_col(p), the
/// row's entries in pattern order (the CSR rows of `a`).
#[inline(always)]
fn csr_product_rows(a: &SpdRows, v: &[f64], r0: usize, out: &mut [f64]) {
    let m = out.len();
    let (start, diag, vr) = (&a.start[r0..r0 + m + 1], &a.diag[r0..r0 + m], &v[r0..r0 + m]);
    for q in 0..m {
        let (s0, e) = (start[q] as usize, start[q + 1] as usize);
        let mut s = diag[q] * vr[q];
        for (&c, &w) in a.col[s0..e].iter().zip(&a.vals[s0..e]) {
            s -= w * v[c as usize];
        }
        out[q] = s;
    }
}

/// The product of one chunk for the width of `a`'s pattern (a trip count the compiler knows).
type Product = fn(Padded, &[f64], &[f64], usize, &mut [f64]);

fn product_for(width: usize) -> Product {
    fn pick<const W: usize>() -> Product {
        product_rows::<W>
    }
    crate::padded_dispatch!(width, pick())
}

/// `out[q] = (A v)_(r0 + q)` for the rows of one chunk: d_i v_i - sum_p vals_p v_col(p), the
/// row's entries in pattern order (`PaddedPattern`: the head slots, then the tail). `v` has one
/// more slot than there are rows, holding +0.0 (the pads' column).
#[inline(always)]
fn product_rows<const W: usize>(a: Padded, diag: &[f64], v: &[f64], r0: usize, out: &mut [f64]) {
    let m = out.len();
    let (pt, pv) = (a.pattern, a.values);
    let (diag, vr) = (&diag[r0..r0 + m], &v[r0..r0 + m]);
    debug_assert_eq!(pt.width, W);
    let pw = W;
    let (col, val) = (&pt.head[r0 * pw..(r0 + m) * pw], &pv.head[r0 * pw..(r0 + m) * pw]);
    let ts = &pt.tail_start[r0..r0 + m + 1];
    for q in 0..m {
        let mut s = diag[q] * vr[q];
        // a fixed trip count: no mispredicted loop exit per row
        let (c, w) = (&col[q * pw..(q + 1) * pw], &val[q * pw..(q + 1) * pw]);
        for k in 0..pw {
            s -= w[k] * v[c[k] as usize];
        }
        let (t0, t1) = (ts[q] as usize, ts[q + 1] as usize);
        if t0 < t1 {
            for (&c, &w) in pt.tail[t0..t1].iter().zip(&pv.tail[t0..t1]) {
                s -= w * v[c as usize];
            }
        }
        out[q] = s;
    }
}

/// The matrix pattern laid out for a product loop whose trip count is the same in every row
/// (`crate::csr::Padded`): a row's first `width` columns in slots of its own, padded with
/// column n (the row count) and value +0.0; the columns past the first `width` of a longer row
/// in the tail, in pattern order. The vector a product reads has a slot n holding +0.0, so a
/// pad subtracts +0.0 * +0.0 = +0.0, which leaves every sum's bits unchanged (s - (+0.0) == s
/// for any s, -0.0 included): the same bits as the plain CSR loop, without its mispredicted
/// loop exit per row (docs/performance.md, "Padded rows").
pub type PaddedPattern = crate::csr::Padded<u32>;

/// The padded layout of the CSR pattern (`start`, `col`) over `start.len() - 1` rows (pad
/// column n), or None when its rows are too regular for it to pay (`csr::Padded::if_irregular`).
pub fn padded_pattern(start: &[u32], col: &[u32]) -> Option<PaddedPattern> {
    let n = start.len() - 1;
    crate::csr::Padded::if_irregular(start, |p| col[p], |_| n as u32)
}

/// Off-diagonal values in the layout of a `PaddedPattern`: `head` (n times its width, +0.0 in
/// the pads) and `tail`.
#[derive(Clone, Debug, Default)]
pub struct PaddedValues {
    pub head: Vec<f64>,
    pub tail: Vec<f64>,
}

impl PaddedValues {
    /// The values `vals` of a CSR pattern with row starts `start` in the layout `p` of that
    /// pattern (`padded_pattern`, or `csr::Padded::with_width` with the pad column n): the same
    /// layout, pads +0.0.
    #[cfg(test)]
    fn of(p: &PaddedPattern, start: &[u32], vals: &[f64]) -> PaddedValues {
        let v = crate::csr::Padded::with_width(start, p.width, |k| vals[k], |_| 0.0);
        PaddedValues { head: v.head, tail: v.tail }
    }
}

/// A matrix's off-diagonal entries in the padded layout: the pattern and its values.
#[derive(Clone, Copy)]
pub struct Padded<'a> {
    pub pattern: &'a PaddedPattern,
    pub values: &'a PaddedValues,
}

/// `a` with its CSR values, made from its padded layout into `owned` if `a` left them out.
fn with_csr<'a>(a: SpdRows<'a>, owned: &'a mut Vec<f64>) -> SpdRows<'a> {
    if a.csr_left_out() {
        *owned = a.padded.expect("CSR values left out without a padded layout").csr_values(a.start);
        SpdRows { vals: owned, ..a }
    } else {
        a
    }
}

impl Padded<'_> {
    /// The values in CSR order for the row starts `start` of the pattern (each row's head
    /// slots up to its length, then its tail).
    fn csr_values(&self, start: &[u32]) -> Vec<f64> {
        let (pt, w) = (self.pattern, self.pattern.width);
        let mut v = Vec::with_capacity(start[start.len() - 1] as usize);
        for r in 0..start.len() - 1 {
            let len = (start[r + 1] - start[r]) as usize;
            v.extend_from_slice(&self.values.head[r * w..r * w + len.min(w)]);
            v.extend_from_slice(&self.values.tail[pt.tail_start[r] as usize..pt.tail_start[r + 1] as usize]);
        }
        v
    }
}

/// sum_i a_i b_i in index order.
#[inline(always)]
fn serial_dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = 0.0;
    for (&x, &y) in a.iter().zip(b) {
        s += x * y;
    }
    s
}

/// One chunk of the start: r holds A x on entry; r = b - A x, z = r / d (as r dinv); returns
/// [sum r z, sum r r] in row order.
#[inline(always)]
fn residual_rows(b: &[f64], dinv: &[f64], r: &mut [f64], z: &mut [f64]) -> [f64; 2] {
    let (mut rz, mut rr) = (0.0, 0.0);
    for (((ri, zi), &bi), &di) in r.iter_mut().zip(z.iter_mut()).zip(b).zip(dinv) {
        *ri = bi - *ri;
        *zi = *ri * di;
        rz += *ri * *zi;
        rr += *ri * *ri;
    }
    [rz, rr]
}

/// One chunk of a CG step: x += alpha p, r -= alpha ap, z = r dinv; returns [sum r z, sum r r]
/// in row order.
#[inline(always)]
fn step_rows(alpha: f64, p: &[f64], ap: &[f64], dinv: &[f64], x: &mut [f64], r: &mut [f64], z: &mut [f64]) -> [f64; 2] {
    // equal-length views: no per-element bounds checks in the loop
    let m = x.len();
    let (p, ap, dinv, r, z) = (&p[..m], &ap[..m], &dinv[..m], &mut r[..m], &mut z[..m]);
    let (mut rz, mut rr) = (0.0, 0.0);
    for q in 0..m {
        x[q] += alpha * p[q];
        r[q] -= alpha * ap[q];
        z[q] = r[q] * dinv[q];
        rz += r[q] * z[q];
        rr += r[q] * r[q];
    }
    [rz, rr]
}

/// Scratch vectors of the CG solve, kept between solves (no allocation per step).
#[derive(Default)]
struct CgWork {
    dinv: Vec<f64>,
    /// Dense block factors of the block-Jacobi preconditioner.
    fac: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
    /// The block solutions of the preconditioner, in block order (`Blocks::apply`).
    block_y: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn laplace(n: usize) -> (Vec<[u32; 2]>, Vec<f64>, Vec<f64>) {
        // 1D chain with a small diagonal shift
        let off: Vec<[u32; 2]> = (0..n as u32 - 1).map(|i| [i, i + 1]).collect();
        let offv = vec![1.0; n - 1];
        let mut diag = vec![1e-3; n];
        for &[i, j] in &off {
            diag[i as usize] += 1.0;
            diag[j as usize] += 1.0;
        }
        (off, diag, offv)
    }

    #[test]
    fn cholesky_and_cg_agree_and_reuse_symbolic() {
        let n = 300;
        let (off, diag, offv) = laplace(n);
        let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let mut s = SpdSolver::new();
        let mut x1 = vec![0.0; n];
        let i1 = s.solve(n, &off, &diag, &offv, &b, &mut x1, LinearSolver::Cholesky);
        assert!(i1.new_symbolic);
        // the solution solves the system
        for i in 0..n {
            let mut ax = diag[i] * x1[i];
            if i > 0 {
                ax -= x1[i - 1];
            }
            if i + 1 < n {
                ax -= x1[i + 1];
            }
            assert!((ax - b[i]).abs() < 1e-9, "row {i}: {ax} vs {}", b[i]);
        }
        let diag2: Vec<f64> = diag.iter().map(|d| d * 1.5).collect();
        let mut x2 = vec![0.0; n];
        let i2 = s.solve(n, &off, &diag2, &offv, &b, &mut x2, LinearSolver::Cholesky);
        assert!(!i2.new_symbolic);
        assert_eq!(s.symbolic_count, 1);
        let mut x3 = vec![0.0; n];
        let i3 = s.solve(n, &off, &diag, &offv, &b, &mut x3, LinearSolver::Cg { tol: 1e-13, max_iter: 10000 });
        assert!(i3.residual <= 1e-13);
        let scale = x1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            assert!((x1[i] - x3[i]).abs() < 1e-8 * scale);
        }
        // warm start from the solution: converged at once
        let i4 = s.solve(n, &off, &diag, &offv, &b, &mut x3, LinearSolver::Cg { tol: 1e-10, max_iter: 10000 });
        assert!(i4.iterations <= 1);
    }

    /// A comb of `m` cells (a spine with a tooth on every second cell) on the unknowns
    /// `base + step * perm(k)`, numbered in a scrambled order (as a mesh numbers them) in which
    /// the smallest unknown lies in the middle of the comb, on a tooth: the comb's pairs.
    /// `m` must be coprime with 38, the scramble's step.
    fn comb(m: usize, base: u32, step: u32) -> Vec<[u32; 2]> {
        let perm = |k: usize| ((38 * (k + m / 2)) % m) as u32;
        assert_eq!((0..m).map(perm).collect::<std::collections::BTreeSet<_>>().len(), m, "38 and m coprime");
        let cell = |k: usize| base + step * perm(k);
        (1..m)
            .map(|k| {
                let parent = if k % 2 == 0 { k - 2 } else { k - 1 };
                [cell(parent).min(cell(k)), cell(parent).max(cell(k))]
            })
            .collect()
    }

    /// True when `run` is connected over `pairs`.
    fn connected(run: &[u32], pairs: &[[u32; 2]]) -> bool {
        let mut reached = vec![run[0]];
        let mut grew = true;
        while grew {
            grew = false;
            for &[a, b] in pairs {
                for (x, y) in [(a, b), (b, a)] {
                    if reached.contains(&x) && run.contains(&y) && !reached.contains(&y) {
                        reached.push(y);
                        grew = true;
                    }
                }
            }
        }
        reached.len() == run.len()
    }

    #[test]
    fn large_pores_split_into_connected_runs() {
        // two large pores (a comb on the even unknowns, one on the odd ones) and a small one
        let (m1, m2) = (3 * MAX_BLOCK + 17, MAX_BLOCK + 93);
        let n = 2 * m1 + 3;
        let mut pairs = comb(m1, 0, 2);
        pairs.extend(comb(m2, 1, 2));
        pairs.extend([[2 * m1 as u32, 2 * m1 as u32 + 1], [2 * m1 as u32 + 1, 2 * m1 as u32 + 2]]);
        // the smallest unknown of the first comb is a tooth in its middle
        let first = comb(m1, 0, 2);
        assert_eq!(first.iter().filter(|p| p.contains(&0)).count(), 1);
        let groups: Vec<Vec<u32>> = vec![
            (0..m1 as u32).map(|k| 2 * k).collect(),
            (0..m2 as u32).map(|k| 1 + 2 * k).collect(),
            vec![2 * m1 as u32, 2 * m1 as u32 + 1, 2 * m1 as u32 + 2],
        ];
        let runs = split_large(n, &pairs, groups.iter().map(|g| &g[..]));
        assert!(runs.contains(&groups[2]), "a small pore is one run");
        assert!(runs.iter().all(|r| r.len() >= 2 && r.len() <= MAX_BLOCK && r.windows(2).all(|w| w[0] < w[1])));
        assert!(runs.windows(2).all(|w| w[0][0] < w[1][0]), "runs listed by their smallest member");
        for g in &groups[..2] {
            let mine: Vec<&Vec<u32>> = runs.iter().filter(|r| g.contains(&r[0])).collect();
            assert!(mine.len() >= g.len().div_ceil(MAX_BLOCK));
            // no unknown in two runs, and nearly all of the pore in runs (a few may be left to Jacobi)
            let mut covered: Vec<u32> = mine.iter().flat_map(|r| r.iter().copied()).collect();
            covered.sort_unstable();
            assert!(covered.windows(2).all(|w| w[0] < w[1]) && covered.iter().all(|i| g.contains(i)));
            assert!(covered.len() + 8 >= g.len(), "{} of {} cells in runs", covered.len(), g.len());
            for r in mine {
                assert!(connected(r, &pairs), "a run of {} members is not connected", r.len());
            }
        }
    }

    #[test]
    fn blocks_follow_the_t2t_channels_of_the_network() {
        // cells: a 301-cell pore (T2T), a 3-cell pore (T2T) with a drained cell on it, and an
        // S2S channel between the two pores, which must not join them
        let m = 301;
        let drained = m + 3;
        let nc = m + 4;
        let mut net = Network { cell_volume: vec![1.0; nc], ..Default::default() };
        let mut chan = comb(m, 0, 1);
        chan.extend([[m as u32, m as u32 + 1], [m as u32 + 1, m as u32 + 2], [m as u32 + 2, drained as u32], [5, m as u32]]);
        net.channel_cells = chan.clone();
        net.channel_kind = vec![super::super::network::CHANNEL_T2T; chan.len()];
        *net.channel_kind.last_mut().unwrap() = super::super::network::CHANNEL_S2S;
        let uid: Vec<u32> = (0..nc as u32).map(|c| if c as usize == drained { u32::MAX } else { c }).collect();
        let pairs: Vec<[u32; 2]> = chan.iter().filter(|&&[a, b]| a as usize != drained && b as usize != drained).copied().collect();
        let (start, col, _) = crate::csr::symmetric(nc - 1, &pairs);
        let bk = Blocks::build(&net, &uid, &start, &col);
        let blocks: Vec<&[u32]> = (0..bk.len()).map(|k| &bk.members[bk.start[k] as usize..bk.start[k + 1] as usize]).collect();
        assert!(blocks.contains(&&[m as u32, m as u32 + 1, m as u32 + 2][..]), "the small pore is one block, without the drained cell");
        let large: Vec<&[u32]> = blocks.iter().copied().filter(|b| (b[0] as usize) < m).collect();
        assert_eq!(large.len() + 1, blocks.len());
        assert!(large.len() >= 2 && large.iter().all(|b| b.len() <= MAX_BLOCK && b.iter().all(|&i| (i as usize) < m)));
        let t2t = comb(m, 0, 1);
        assert!(large.iter().all(|b| connected(b, &t2t)));
    }

    #[test]
    fn a_pore_within_the_block_limit_is_solved_in_few_iterations() {
        // a pore of 201 cells (larger than the 87-186-cell pores of the reference specimen's
        // triangle run, above the old limit of 64) with a stiff inner coupling, its cells
        // interleaved with other unknowns and weakly linked to them: one block, so CG needs
        // few iterations; cut into runs of 64 unknowns in unknown order (the old rule) it
        // needs many
        let m = 201;
        assert!(m <= MAX_BLOCK, "the test needs the pore in one block");
        let n = 2 * m;
        let inner = comb(m, 0, 2);
        let mut all = inner.clone();
        let mut offv = vec![1e6; inner.len()];
        for k in 0..m as u32 {
            all.push([2 * k, 2 * k + 1]);
            offv.push(1.0);
        }
        let (start, col, src) = crate::csr::symmetric(n, &all);
        let vals: Vec<f64> = src.iter().map(|&k| offv[k as usize]).collect();
        let diag: Vec<f64> = (0..n).map(|i| 1e-3 + (start[i]..start[i + 1]).map(|e| vals[e as usize]).sum::<f64>()).collect();
        let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let group: Vec<u32> = (0..m as u32).map(|k| 2 * k).collect();
        let iterations = |runs: Vec<Vec<u32>>| {
            let bk = Blocks::from_runs(n, &start, &col, runs.iter().map(|r| &r[..]));
            let a = SpdRows { start: &start, col: &col, vals: &vals, diag: &diag, blocks: Some(&bk), padded: None };
            let mut x = vec![0.0; n];
            let info = SpdSolver::new().solve_rows(a, &b, &mut x, LinearSolver::Cg { tol: 1e-10, max_iter: 5000 });
            assert!(!info.fallback && info.residual <= 1e-10);
            info.iterations
        };
        let whole = iterations(vec![group.clone()]);
        let cut = iterations(group.chunks(64).map(|c| c.to_vec()).collect());
        // measured: 11 and 171
        assert!(whole <= 15, "{whole} iterations with the pore as one block");
        assert!(cut >= 5 * whole, "{cut} iterations with the pore cut into runs of 64, {whole} whole");
    }

    #[test]
    fn block_preconditioner_solves_each_block_and_sums_r_z() {
        // more unknowns than PAR_MIN, so that the chunked passes run in parallel on a pool of
        // several threads, with blocks inside chunks, across a chunk boundary, and with members
        // that interleave with unknowns outside the blocks
        let c = chunks::FLUID as u32;
        let n = crate::fluid::PAR_MIN + 2 * chunks::FLUID + 123;
        let (off, mut diag, offv) = laplace(n);
        let (start, col, src) = crate::csr::symmetric(n, &off);
        let vals: Vec<f64> = src.iter().map(|&k| offv[k as usize] * (1.0 + 0.37 * ((k * 13 % 7) as f64))).collect();
        for i in 0..n {
            // diagonally dominant with uneven entries: SPD
            diag[i] = 1e-3 + (start[i]..start[i + 1]).map(|e| vals[e as usize]).sum::<f64>() * (1.0 + 0.01 * (i % 97) as f64);
        }
        let mut runs: Vec<Vec<u32>> = vec![vec![0, 1], vec![2, 3, 4], vec![5, 6, 7, 8], vec![9, 10, 11, 12, 13], (20..27).collect()];
        runs.push(vec![30, 32, 34]); // interleaved with 31 and 33
        runs.push(vec![c - 2, c - 1, c, c + 1]); // across the first chunk boundary
        runs.push(vec![2 * c - 1, 2 * c, 2 * c + 5]);
        for k in 0..400u32 {
            let i = 3 * c + 7 * k;
            runs.push(if k % 3 == 0 { vec![i, i + 1] } else { vec![i, i + 2, i + 3] });
        }
        let bk = Blocks::from_runs(n, &start, &col, runs.iter().map(|r| r.as_slice()));
        assert_eq!(bk.len(), runs.len());
        let r: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let jacobi: Vec<f64> = (0..n).map(|i| r[i] / diag[i]).collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut fac = Vec::new();
                bk.factor(&diag, &vals, &mut fac);
                let (mut z, mut y) = (jacobi.clone(), Vec::new());
                let rz = bk.apply(&fac, &r, &mut z, &mut y);
                (z, rz, y)
            })
        };
        let (z, rz, y) = run(1);
        let (z3, rz3, _) = run(3);
        assert_eq!(rz.to_bits(), rz3.to_bits(), "r.z differs between 1 and 3 threads");
        assert!(z.iter().zip(&z3).all(|(a, b)| a.to_bits() == b.to_bits()), "z differs between 1 and 3 threads");
        // the fused pass equals a scatter of the block solutions followed by `dot`
        let mut scattered = jacobi.clone();
        for (&i, &v) in bk.members.iter().zip(&y) {
            scattered[i as usize] = v;
        }
        assert!(z.iter().zip(&scattered).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(rz.to_bits(), dot(&r, &scattered).to_bits());
        // each block solved: (A_BB z_B)_i = r_i; the other unknowns keep r / d
        for g in &runs {
            for &i in g {
                let mut s = diag[i as usize] * z[i as usize];
                for e in start[i as usize]..start[i as usize + 1] {
                    if g.contains(&col[e as usize]) {
                        s -= vals[e as usize] * z[col[e as usize] as usize];
                    }
                }
                assert!((s - r[i as usize]).abs() < 1e-12 * r[i as usize].abs().max(1.0), "row {i}: {s} vs {}", r[i as usize]);
            }
        }
        let member = crate::csr::positions(&bk.members, n);
        for i in 0..n {
            if member[i] == u32::MAX {
                assert_eq!(z[i].to_bits(), jacobi[i].to_bits(), "unknown {i} outside the blocks changed");
            }
        }
    }

    /// The dense matrix (row-major) of the block of all `diag.len()` unknowns of the pattern
    /// `start` / `col` with off-diagonal values `vals`, as `Blocks::factor` fills it.
    fn dense_block(start: &[u32], col: &[u32], vals: &[f64], diag: &[f64]) -> Vec<f64> {
        let nb = diag.len();
        let mut f = vec![0.0; nb * nb];
        for q in 0..nb {
            f[q * nb + q] = diag[q];
            for e in start[q]..start[q + 1] {
                f[q * nb + col[e as usize] as usize] -= vals[e as usize];
            }
        }
        f
    }

    #[test]
    fn small_blocks_are_listed_first_and_have_the_bits_of_the_envelope_path() {
        // runs of 5, 2, 3, 2, 4 members: listed 2, 2, 3, 4, 5, each class in the order given
        let n = 16;
        let chain: Vec<[u32; 2]> = (1..n as u32).map(|i| [i - 1, i]).collect();
        let (start, col, _) = crate::csr::symmetric(n, &chain);
        let runs: Vec<Vec<u32>> = vec![vec![0, 1, 2, 3, 4], vec![5, 6], vec![7, 8, 9], vec![10, 11], vec![12, 13, 14, 15]];
        let bk = Blocks::from_runs(n, &start, &col, runs.iter().map(|r| &r[..]));
        let listed: Vec<&[u32]> = (0..bk.len()).map(|k| &bk.members[bk.start[k] as usize..bk.start[k + 1] as usize]).collect();
        assert_eq!(listed, [&runs[1][..], &runs[3], &runs[2], &runs[4], &runs[0]]);
        // many runs of each class, given from the highest unknown down: each class keeps that
        // order (a sort that is not stable scrambles it)
        let n = 600;
        let chain: Vec<[u32; 2]> = (1..n as u32).map(|i| [i - 1, i]).collect();
        let (start, col, _) = crate::csr::symmetric(n, &chain);
        let mut runs: Vec<Vec<u32>> = Vec::new();
        let mut i = n as u32;
        for k in 0.. {
            let len = [2, 3, 2, 5, 4, 2, 3][k % 7];
            if i < len {
                break;
            }
            i -= len;
            runs.push((i..i + len).collect());
        }
        let bk = Blocks::from_runs(n, &start, &col, runs.iter().map(|r| &r[..]));
        let listed: Vec<&[u32]> = (0..bk.len()).map(|k| &bk.members[bk.start[k] as usize..bk.start[k + 1] as usize]).collect();
        let mut want: Vec<&[u32]> = Vec::new();
        for class in [2, 3, 4, 5] {
            want.extend(runs.iter().filter(|r| r.len().min(5) == class).map(|r| &r[..]));
        }
        assert_eq!(listed, want);
        // every pattern of 2-4 members (a pair present or not), against the envelope Cholesky
        // and the transpose to each column's envelope that the larger blocks get; each also
        // with a diagonal far too small for its couplings (not positive definite: the diagonal
        // fallback, Jacobi on the block)
        for nb in 2..=4usize {
            let all: Vec<[u32; 2]> = (0..nb as u32).flat_map(|i| (0..i).map(move |j| [j, i])).collect();
            for (mask, definite) in (0u32..1 << all.len()).flat_map(|m| [(m, true), (m, false)]) {
                let pairs: Vec<[u32; 2]> = all.iter().enumerate().filter(|&(q, _)| mask >> q & 1 == 1).map(|(_, &p)| p).collect();
                let (start, col, src) = crate::csr::symmetric(nb, &pairs);
                let vals: Vec<f64> = src.iter().map(|&k| 0.3 + ((k * 5 % 7) as f64) / 4.0).collect();
                let row_sum = |i: usize| (start[i]..start[i + 1]).map(|e| vals[e as usize]).sum::<f64>();
                let diag: Vec<f64> = (0..nb).map(|i| if definite { 1e-3 + row_sum(i) * (1.0 + 0.1 * i as f64) } else { 1e-3 + 1e-3 * row_sum(i) }).collect();
                let run: Vec<u32> = (0..nb as u32).collect();
                let bk = Blocks::from_runs(nb, &start, &col, std::iter::once(&run[..]));
                let mut fac = Vec::new();
                bk.factor(&diag, &vals, &mut fac);
                let mut want = dense_block(&start, &col, &vals, &diag);
                let pd = cholesky_envelope(nb, &bk.env_first, &bk.env_last, &mut want);
                assert_eq!(pd, definite || pairs.is_empty(), "{nb} members, pairs {pairs:?}");
                if !pd {
                    want.fill(0.0);
                    for q in 0..nb {
                        want[q * nb + q] = diag[q].sqrt();
                    }
                }
                for i in 0..nb {
                    for q in i + 1..bk.env_last[i] as usize + 1 {
                        want[i * nb + q] = want[q * nb + i];
                    }
                }
                assert!(fac.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "{nb} members, pairs {pairs:?}: factors differ");
                let r: Vec<f64> = (0..nb).map(|i| [1.5, -0.0, -2.25, 0.0][i]).collect();
                let mut y = Vec::new();
                bk.solve_blocks(&fac, &r, &mut y);
                let mut x = r.clone();
                block_solve_envelope(nb, &bk.env_first, &bk.env_last, &want, &mut x);
                assert!(y.iter().zip(&x).all(|(a, b)| a.to_bits() == b.to_bits()), "{nb} members, pairs {pairs:?}: solutions differ");
            }
        }
    }

    #[test]
    fn envelope_cholesky_has_the_bits_of_the_dense_one() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        // blocks of 5-80 unknowns whose couplings are mostly to near neighbours in the order
        // (a narrow envelope with holes), a few far ones (rows whose envelope starts early),
        // and one block with a single long-range pair
        for case in 0..40 {
            let nb = [5, 6, 9, 17, 33, 80][case % 6];
            let mut pairs: Vec<[u32; 2]> = Vec::new();
            for i in 1..nb as u32 {
                for j in i.saturating_sub(4)..i {
                    if rng.random_range(0..3) > 0 {
                        pairs.push([j, i]);
                    }
                }
                if case % 5 == 0 && rng.random_range(0..12) == 0 {
                    pairs.push([rng.random_range(0..i), i]);
                }
            }
            if case == 7 {
                pairs = vec![[0, nb as u32 - 1]];
            }
            // two halves that do not touch: the first half's envelope ends before the second
            let half = nb as u32 / 2;
            if case % 6 == 2 {
                pairs.retain(|&[a, b]| (a < half) == (b < half));
            }
            let (start, col, src) = crate::csr::symmetric(nb, &pairs);
            let vals: Vec<f64> = src.iter().map(|&k| 0.5 + ((k * 7 % 11) as f64) / 3.0).collect();
            let diag: Vec<f64> =
                (0..nb).map(|i| 1e-3 + (start[i]..start[i + 1]).map(|e| vals[e as usize]).sum::<f64>() * (1.0 + 0.05 * (i % 5) as f64)).collect();
            let run: Vec<u32> = (0..nb as u32).collect();
            let bk = Blocks::from_runs(nb, &start, &col, std::iter::once(&run[..]));
            let mut fac = Vec::new();
            bk.factor(&diag, &vals, &mut fac);
            // the dense factor of the same block
            let mut dense = dense_block(&start, &col, &vals, &diag);
            assert!(cholesky(nb, &mut dense));
            for i in 0..nb {
                for q in i + 1..nb {
                    dense[i * nb + q] = dense[q * nb + i];
                }
            }
            assert!(fac.iter().zip(&dense).all(|(a, b)| a.to_bits() == b.to_bits()), "case {case}: factors differ");
            // right-hand sides with zeros of both signs next to negative values, so that the
            // skipped +0.0 products meet sums that are -0.0
            for trial in 0..20 {
                let r: Vec<f64> = (0..nb)
                    .map(|_| match rng.random_range(0..6) {
                        0 => -0.0,
                        1 => 0.0,
                        2 if trial % 2 == 0 => -0.0,
                        _ => rng.random_range(-2.0..2.0),
                    })
                    .collect();
                let mut y = Vec::new();
                bk.solve_blocks(&fac, &r, &mut y);
                let mut want = r.clone();
                block_solve(nb, &dense, &mut want);
                assert!(y.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "case {case}, trial {trial}: solutions differ");
            }
            // the first half -0.0 and the second negative: in the backward pass the first
            // half's sums are -0.0 where the terms past their envelope enter (-0.0 - (+0.0 *
            // negative) is +0.0)
            let split: Vec<f64> = (0..nb).map(|i| if (i as u32) < half { -0.0 } else { -1.0 - i as f64 }).collect();
            let mut y = Vec::new();
            bk.solve_blocks(&fac, &split, &mut y);
            let mut want = split.clone();
            block_solve(nb, &dense, &mut want);
            assert!(y.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "case {case}: split right-hand side");
            let all_minus_zero = vec![-0.0; nb];
            let mut y = Vec::new();
            bk.solve_blocks(&fac, &all_minus_zero, &mut y);
            let mut want = all_minus_zero.clone();
            block_solve(nb, &dense, &mut want);
            assert!(y.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "case {case}: -0.0 right-hand side");
        }
    }

    #[test]
    fn padded_products_have_the_bits_of_the_row_loop() {
        // rows of 0-11 entries, values and a vector with zeros of both signs (a row whose sum
        // is -0.0 must stay -0.0: the pads subtract +0.0)
        let n = 300;
        let mut start = vec![0u32];
        let mut col = Vec::new();
        for i in 0..n {
            let len = if i % 50 == 7 { 11 } else { [0, 1, 3, 4, 4, 5, 5, 6][(i * 7) % 8] };
            for k in 0..len {
                col.push(((i * 31 + k * 17 + 1) % n) as u32);
            }
            start.push(col.len() as u32);
        }
        let vals: Vec<f64> = (0..col.len()).map(|k| if k % 13 == 0 { 0.0 } else { 0.1 + (k % 7) as f64 * 0.37 }).collect();
        let diag: Vec<f64> = (0..n).map(|i| 3.0 + (i % 5) as f64).collect();
        let mut v: Vec<f64> = (0..n)
            .map(|i| {
                if i % 11 == 0 {
                    -0.0
                } else if i % 17 == 0 {
                    0.0
                } else {
                    ((i * 7919) % 1000) as f64 / 500.0 - 1.0
                }
            })
            .collect();
        // a row whose neighbours are all +0.0 and whose own value is -0.0 sums to -0.0
        for p in start[4] as usize..start[5] as usize {
            v[col[p] as usize] = 0.0;
        }
        v[4] = -0.0;
        let plain: Vec<f64> = (0..n)
            .map(|i| {
                let mut s = diag[i] * v[i];
                for p in start[i] as usize..start[i + 1] as usize {
                    s -= vals[p] * v[col[p] as usize];
                }
                s
            })
            .collect();
        assert!(plain[4] == 0.0 && plain[4].is_sign_negative());
        let mut vs = v.clone();
        vs.push(0.0);
        let chosen = padded_pattern(&start, &col).expect("irregular rows").width;
        for width in 1..=8 {
            let pattern = crate::csr::Padded::with_width(&start, width, |p| col[p], |_| n as u32);
            let values = PaddedValues::of(&pattern, &start, &vals);
            let a = Padded { pattern: &pattern, values: &values };
            let mut out = vec![f64::NAN; n];
            // in two chunks, as the solver runs them
            let (lo, hi) = out.split_at_mut(128);
            product_for(width)(a, &diag, &vs, 0, lo);
            product_for(width)(a, &diag, &vs, 128, hi);
            for i in 0..n {
                assert_eq!(out[i].to_bits(), plain[i].to_bits(), "width {width}, row {i}");
            }
        }
        // 2 % of the rows have more than 6 entries, 14 % more than 5
        assert_eq!(chosen, 6);
        // rows that nearly all have the width's length get no padded layout
        assert!(padded_pattern(&[0, 3, 6, 9, 12], &[1, 2, 3, 0, 2, 3, 0, 1, 3, 0, 1, 2]).is_none());
        // a whole CG solve: the same bits with the padded layout as over the CSR rows (an SPD
        // matrix on the pattern above, made symmetric)
        let pairs: Vec<[u32; 2]> = (0..n)
            .flat_map(|i| (start[i]..start[i + 1]).map(move |p| (i, p)))
            .filter_map(|(i, p)| {
                let j = col[p as usize] as usize;
                (i < j).then_some([i as u32, j as u32])
            })
            .collect();
        let (s2, c2, src) = crate::csr::symmetric(n, &pairs);
        let offv: Vec<f64> = (0..pairs.len()).map(|k| 0.2 + (k % 5) as f64 * 0.3).collect();
        let v2: Vec<f64> = src.iter().map(|&k| offv[k as usize]).collect();
        let d2: Vec<f64> = (0..n).map(|i| 1e-2 + (s2[i]..s2[i + 1]).map(|e| v2[e as usize]).sum::<f64>()).collect();
        let b2: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let pattern = padded_pattern(&s2, &c2).expect("irregular rows");
        let values = PaddedValues::of(&pattern, &s2, &v2);
        let method = LinearSolver::Cg { tol: 1e-12, max_iter: 500 };
        let mut xs = Vec::new();
        for padded in [None, Some(Padded { pattern: &pattern, values: &values })] {
            let mut x = vec![0.0; n];
            let a = SpdRows { start: &s2, col: &c2, vals: &v2, diag: &d2, blocks: None, padded };
            let info = SpdSolver::new().solve_rows(a, &b2, &mut x, method);
            assert!(info.iterations > 3 && !info.fallback, "{info:?}");
            xs.push(x);
        }
        assert!(xs[0].iter().zip(&xs[1]).all(|(a, b)| a.to_bits() == b.to_bits()));
        // with the CSR values left out (as `assemble` leaves them for CG): the same CG bits,
        // and a Cholesky solve, direct or as the fallback of a CG that cannot reach its
        // tolerance in 2 iterations, gets them back from the padded layout: the bits of the
        // solve with them
        let padded = Some(Padded { pattern: &pattern, values: &values });
        assert_eq!(Padded { pattern: &pattern, values: &values }.csr_values(&s2), v2);
        let solve = |vals: &[f64], method| {
            let mut x = vec![0.0; n];
            let info = SpdSolver::new().solve_rows(SpdRows { start: &s2, col: &c2, vals, diag: &d2, blocks: None, padded }, &b2, &mut x, method);
            (x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), info.fallback)
        };
        assert_eq!(solve(&[], method), solve(&v2, method));
        assert_eq!(xs[1].iter().map(|v| v.to_bits()).collect::<Vec<_>>(), solve(&[], method).0);
        let short = LinearSolver::Cg { tol: 1e-12, max_iter: 2 };
        for m in [LinearSolver::Cholesky, short] {
            let (with, without) = (solve(&v2, m), solve(&[], m));
            assert_eq!(with, without, "{m:?}");
            assert_eq!(with.1, m == short, "{m:?} falls back");
        }
    }

    #[test]
    fn chunked_dots_do_not_depend_on_the_pool() {
        let n = 3 * chunks::FLUID + 17 + crate::fluid::PAR_MIN;
        let v: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1013) as f64 * 1e-3 - 0.3).collect();
        let ones = vec![1.0; n];
        let run = |th: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(th).build().unwrap();
            pool.install(|| [dot(&v, &ones), dot(&v, &v)])
        };
        let a = run(1);
        assert_eq!(a.map(f64::to_bits), run(3).map(f64::to_bits));
        // and equals the serial chunk-by-chunk sum
        let mut s = 0.0;
        for c in v.chunks(chunks::FLUID) {
            s += c.iter().fold(0.0, |a, b| a + b);
        }
        assert_eq!(a[0].to_bits(), s.to_bits());
    }
}
