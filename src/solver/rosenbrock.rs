//! ROS34PW2 (Rang & Angermann, BIT 45 (2005) 761–787): a 4-stage, order-3, L-stable,
//! stiffly accurate Rosenbrock-W method with an embedded order-2 solution. A W-method stays
//! accurate with an approximate Jacobian, and as a one-step method its whole state is
//! (t, x, h): it restarts at once after an input change, an event or a restored FMU state.
//!
//! Mode switches: when an accepted step ends with an event function positive, the crossing is
//! bracketed and found by the Illinois method on the step length, re-integrating from the
//! step's start, so the switch happens on an integrated state, not on an interpolant. Kinks
//! (a turned kink function at a step's end, accepted or rejected) are located the same way,
//! and the step is cut there.
//!
//! With [`Rosenbrock::switching`] the integrator takes Dormand–Prince 5(4) steps
//! (`dopri.rs`) while the problem is not stiff at the step its accuracy allows, and
//! ROS34PW2 steps while it is (the switching rules at [`STIFF_LIMIT`] and
//! [`EXPLICIT_STABLE`]).

use super::dopri;
use super::linalg::Lu;
use super::{kink_crossing, kink_sides, max_event, turned_kinks, EventLog, HybridSystem};
use crate::ad::Real;

const GAMMA: f64 = 0.435_866_521_508_459;
/// Stage weights α_ij (state arguments) and γ_ij (Jacobian couplings), lower triangular.
const ALPHA: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [0.871_733_043_016_918, 0.0, 0.0],
    [0.844_570_600_153_694_2, -0.112_990_642_364_841_85, 0.0],
    [0.0, 0.0, 1.0],
];
const GAMMA_IJ: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [-0.871_733_043_016_918, 0.0, 0.0],
    [-0.903_380_570_130_440_8, 0.054_180_672_388_095_326, 0.0],
    [
        0.242_123_807_060_953_46,
        -1.223_250_583_904_514_7,
        0.545_260_255_335_102_1,
    ],
];
const B: [f64; 4] = [
    0.242_123_807_060_953_46,
    -1.223_250_583_904_514_7,
    1.545_260_255_335_102,
    GAMMA,
];
const B_HAT: [f64; 4] = [
    0.378_109_031_458_193_7,
    -0.096_042_292_212_423_18,
    0.5,
    0.217_933_260_754_229_5,
];

/// Stage times α_i = Σ_j α_ij and ∂f/∂t weights γ_i = γ + Σ_j γ_ij (non-autonomous form).
const ALPHA_SUM: [f64; 4] = [
    0.0,
    ALPHA[1][0],
    ALPHA[2][0] + ALPHA[2][1],
    ALPHA[3][0] + ALPHA[3][1] + ALPHA[3][2],
];
const GAMMA_SUM: [f64; 4] = [
    GAMMA,
    GAMMA + GAMMA_IJ[1][0],
    GAMMA + GAMMA_IJ[2][0] + GAMMA_IJ[2][1],
    GAMMA + GAMMA_IJ[3][0] + GAMMA_IJ[3][1] + GAMMA_IJ[3][2],
];

/// The method in the variables u = Γ k (Hairer & Wanner, Solving ODEs II, IV.7), Γ the lower
/// triangle of γ_ij with γ on its diagonal: a stage is then
/// (I/(hγ) − A) u_i = f(x + Σ_j a_ij u_j) + Σ_j c_ij u_j / h, with no product by the Jacobian,
/// and x₁ = x + Σ m_i u_i. (a_ij) = (α_ij) Γ⁻¹, (c_ij) = −Γ⁻¹ below the diagonal, m = b Γ⁻¹,
/// and the error estimate's weights (b − b̂) Γ⁻¹; formed at compile time.
struct Transformed {
    a: [[f64; 4]; 4],
    c: [[f64; 4]; 4],
    m: [f64; 4],
    e: [f64; 4],
}

const fn transformed() -> Transformed {
    // Γ⁻¹ by forward substitution on the lower-triangular Γ.
    let mut g = [[0.0; 4]; 4];
    let mut i = 0;
    while i < 4 {
        g[i][i] = 1.0 / GAMMA;
        let mut j = 0;
        while j < i {
            let mut sum = 0.0;
            let mut k = j;
            while k < i {
                sum += GAMMA_IJ[i][k] * g[k][j];
                k += 1;
            }
            g[i][j] = -sum / GAMMA;
            j += 1;
        }
        i += 1;
    }
    let mut t = Transformed {
        a: [[0.0; 4]; 4],
        c: [[0.0; 4]; 4],
        m: [0.0; 4],
        e: [0.0; 4],
    };
    let mut i = 0;
    while i < 4 {
        let mut j = 0;
        while j < 4 {
            let mut k = 0;
            while k < 3 {
                t.a[i][j] += ALPHA[i][k] * g[k][j];
                k += 1;
            }
            if j < i {
                t.c[i][j] = -g[i][j];
            }
            t.m[j] += B[i] * g[i][j];
            t.e[j] += (B[i] - B_HAT[i]) * g[i][j];
            j += 1;
        }
        i += 1;
    }
    t
}

const TRANSFORMED: Transformed = transformed();

/// The linearisation a step is taken with: time, f(t, x) and ∂f/∂t (if t appears); ∂f/∂x is
/// the solver's `jac`, read in place.
struct Linearization<'a, const N: usize> {
    t: f64,
    f0: &'a [f64; N],
    f_t: Option<[f64; N]>,
    /// The states' scales, which weigh the step's error.
    scale: &'a [f64; N],
}

/// The work arrays of a step's stages.
struct Stages<const N: usize> {
    /// The stages u_i in packed coordinates: u[i][r] belongs to state idx[r].
    u: [[f64; N]; 4],
    /// A stage's state argument: x with the active states' entries replaced, stage by stage.
    xs: [f64; N],
    /// A stage's derivative (only its active states' entries are read).
    rhs: [f64; N],
}

/// Counters of the work done, for benchmarks and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub steps: u64,
    pub rejected: u64,
    pub rhs_evals: u64,
    pub jacobians: u64,
    pub events: u64,
    /// Kinks a step was ended at ([`HybridSystem::kinks`]).
    pub kinks: u64,
    /// Accepted steps taken by the explicit method (see [`Rosenbrock::switching`]).
    pub explicit_steps: u64,
}

/// Steps a Jacobian is reused for: a W-method keeps its order with an outdated Jacobian.
/// Measured (callgrind, with [`FRESH_JACOBIAN_ERROR`]): 16 instead of 8 takes 4–8 % fewer
/// instructions on S1, S2 and S3 at the same or better accuracy; 32 takes more steps.
pub const MAX_JACOBIAN_AGE: u32 = 16;

/// Error norm beyond which a rejected step with an outdated Jacobian is retried with a fresh
/// one before it is shrunk: an outdated Jacobian shows as lost stability, errors far above
/// the tolerance; a moderate excess is the step size's, which shrinking fixes. Measured on the
/// position servo (S2, rtol 2.5e-6): retrying every rejection (threshold 1) costs 9 % more
/// instructions for the same accuracy.
pub const FRESH_JACOBIAN_ERROR: f64 = 10.0;

#[derive(Clone, Debug)]
pub struct Rosenbrock<const N: usize> {
    pub rtol: f64,
    /// Step size to try next \[s\]; part of the FMU state so a restore continues identically.
    pub h: f64,
    /// The Jacobian in use and the number of steps it has served (0: none yet). Part of the
    /// FMU state, like h; read with [`Self::jac`], replaced with [`Self::set_jac`].
    jac: [[f64; N]; N],
    pub jac_age: u32,
    /// The step size h_W of the Newton matrix W = I − h_W γ J in use (NaN: none yet): steps
    /// within [`REUSE_W`] of it keep W. Part of the FMU state, like h, as the steps depend on
    /// it.
    pub h_w: f64,
    /// Step attempts W has served since it was formed at h_W: from
    /// [`W_AGE_FOR_INVERSE`] on, the stages multiply by W⁻¹ instead of substituting. Part
    /// of the FMU state, like h_W, as the rounding of the stages depends on it.
    pub w_age: u32,
    pub h_max: f64,
    /// Internal-step budget: `max_steps` per `integrate` call plus `max_steps_per_second`
    /// per simulated second — bounded cost on any input, ample for violent scenarios (the
    /// cavitating position servo needs 2·10³ steps per second at rtol 1e-5, 8·10⁴ at 1e-10).
    pub max_steps: u64,
    pub max_steps_per_second: f64,
    /// Take Dormand–Prince steps while the problem is not stiff at the step its accuracy
    /// allows, ROS34PW2 steps where it is (off: ROS34PW2 throughout). A configuration, not
    /// state.
    pub switching: bool,
    /// The method in use: Dormand–Prince (true) or ROS34PW2. Part of the FMU state.
    pub explicit: bool,
    /// Consecutive explicit steps the implicit method would take as well (stiff, or far more
    /// accurate than asked on a communication point): at [`IMPLICIT_VOTES`] the integrator
    /// turns implicit. Part of the FMU state.
    pub implicit_votes: u32,
    /// Consecutive explicit steps since the last vote for the implicit method: at
    /// [`CALM_STEPS`] the votes are cleared. Part of the FMU state.
    pub calm_steps: u32,
    pub stats: Stats,
    /// Scratch for the Newton matrix and its factors, rewritten over the active block before a
    /// step reads them whenever h_W, the Jacobian or the active states changed (`lu_h`): not
    /// FMU state, so neither saved nor restored.
    lu: Lu<N>,
    /// Scratch: `jac` over the active states of the `integrate` call in progress, packed (row
    /// and column r are state idx[r]), from which W is formed; rewritten on
    /// entry to `integrate` and with every new Jacobian, not FMU state.
    jac_packed: [[f64; N]; N],
    /// The h_W the factors in `lu` were formed with, from `jac_packed` over `lu_idx` (NaN:
    /// none); being a pure function of those, they are refactored, never saved.
    lu_h: f64,
    lu_idx: [usize; N],
    lu_na: usize,
    /// `jac` changed since `jac_packed` was copied from it (a restored state): repack.
    jac_changed: bool,
    /// Scratch: the explicit steps' stages, written before they are read; not FMU state.
    dp: dopri::Stages<N>,
}

/// Attempts a Newton matrix W must have served before the stages switch from the LU
/// substitutions to a product with W⁻¹ (formed once, n substitutions): the product has no chain
/// of dependent rows, which pays once W is kept for long, but not for a W refactored every
/// other step. Callgrind instructions in fmi2DoStep of the bench scenarios at rtol 1e-6
/// (`valgrind --tool=callgrind servo-bench cabi ...`, bench/README.md): against never
/// inverting, S3 −0.16 % and S2 +0.17 %; always inverting costs S2 +0.58 %.
pub const W_AGE_FOR_INVERSE: u32 = 2;

/// Precision, relative to the step, to which a kink is located: a step that misses it by δ
/// takes an error of the order of the jump in the derivative times δ². Measured on S2: 1e-6,
/// 1e-3 and 1e-1 give the same steps and accuracy within the limit cycle's scatter; 1e-3
/// stays within the cavitation knee's own width (~1 µs of ~300 µs steps).
pub const KINK_LOCATION: f64 = 1e-3;

/// The stiffness estimate h·|λ| of an explicit step beyond which it counts as stiff: the
/// Dormand–Prince method's stability boundary on the negative real axis is at ≈ −3.3 (the
/// value DOPRI5 uses, Hairer & Wanner).
pub const STIFF_LIMIT: f64 = 3.25;

/// Lag of an explicit step (`dopri::error_and_stiffness`) beyond which it counts as stiff
/// even where the DOPRI5 estimate says not: the step left the state nearly where it was
/// though its initial slope says otherwise, as a step at the stability boundary does (the lag
/// of y' = λy passes 0.9 at hλ ≈ −3.1). Seen on the default experiment after the end-stop
/// impact at rtol 1e-4: DP5 held chamber B 25 kPa above its equilibrium for a second, at a
/// fixed point of the step map (x_{n+1} = x_n, f ≠ 0) that its step-size controller held too
/// (error 0.59 every step), with the chord estimate at 2.2 and h·ρ(J) 1.7 there.
pub const STALLED_LAG: f64 = 0.9;

/// Votes for the implicit method a stalled step casts: three in a row turn the integration
/// implicit. A single one is no sign: a step across a turning point lags as much (S2's limit
/// cycle has such steps; switching at the first took 5,759 steps instead of 3,906 at 1e-5).
pub const STALLED_VOTES: u32 = IMPLICIT_VOTES / 3;

/// Consecutive explicit steps for the implicit method after which the integrator turns
/// implicit: an explicit method at its stability boundary still converges, with its step
/// held there by rejections, so a few stiff steps are no reason to switch (DOPRI5 waits for
/// 15 to report stiffness).
pub const IMPLICIT_VOTES: u32 = 15;

/// Consecutive explicit steps with no vote for the implicit method that clear the votes
/// (DOPRI5's count for leaving its stiffness alarm).
pub const CALM_STEPS: u32 = 6;

/// Error norm of an explicit step that lands on a communication point below which the step
/// counts for the implicit method: 1e-3 of the tolerance. Measured on the real-time run (S3,
/// 1 ms steps): at rtol 1e-3 the explicit steps' errors are 1e-6 to 1e-3 and ROS34PW2 takes the
/// same one step per millisecond, at rtol 1e-6 they are 1e-3 to 0.1 and ROS34PW2 needs 2.7.
pub const OVERACCURATE: f64 = 1e-3;

/// h·ρ(J) at or below which a Jacobian renewed for its age hands the integration to the
/// explicit method:
/// well inside its stability region, so that the step can grow before it is stiff.
pub const EXPLICIT_STABLE: f64 = 2.0;

/// Relative change of h within which a step keeps the Newton matrix W = I − h_W γ J it
/// has: the step is then exactly the W-method with Jacobian approximation A = (h_W/h) J (its
/// stage matrix I/(hγ) − A is W/(hγ)), and a W-method keeps its order with any A.
pub const REUSE_W: f64 = 0.2;

/// How an integration ended short of its target.
#[derive(Debug)]
pub struct IntegrationFailure {
    pub message: String,
}

impl<const N: usize> Rosenbrock<N> {
    pub fn new(rtol: f64) -> Self {
        Rosenbrock {
            rtol,
            h: 1e-6,
            jac: [[0.0; N]; N],
            jac_age: 0,
            h_w: f64::NAN,
            w_age: 0,
            h_max: 1e-2,
            max_steps: 50_000,
            max_steps_per_second: 5e5,
            switching: false,
            explicit: false,
            implicit_votes: 0,
            calm_steps: 0,
            stats: Stats::default(),
            lu: Lu::new(),
            jac_packed: [[0.0; N]; N],
            lu_h: f64::NAN,
            lu_idx: [0; N],
            lu_na: 0,
            jac_changed: true,
            dp: dopri::Stages::new(),
        }
    }

    /// The integrator that takes Dormand–Prince steps where the problem is not stiff
    /// ([`Self::switching`]).
    pub fn switching(self) -> Self {
        Rosenbrock {
            switching: true,
            ..self
        }
    }

    /// The Jacobian in use (FMU state).
    pub fn jac(&self) -> &[[f64; N]; N] {
        &self.jac
    }

    /// Replaces the Jacobian in use (restoring an FMU state); the next step packs it anew.
    pub fn set_jac(&mut self, jac: [[f64; N]; N]) {
        self.jac = jac;
        self.jac_changed = true;
    }

    /// Copies the active block of `self.jac` into `self.jac_packed`; the factors of W no
    /// longer apply if that changed it or the active states.
    fn pack_jacobian(&mut self, idx: &[usize]) {
        let mut same = self.lu_na == idx.len() && self.lu_idx[..idx.len()] == *idx;
        for (row, &i) in self.jac_packed.iter_mut().zip(idx) {
            for (p, &j) in row.iter_mut().zip(idx) {
                let v = self.jac[i][j];
                same &= p.to_bits() == v.to_bits();
                *p = v;
            }
        }
        if !same {
            self.lu_h = f64::NAN;
        }
        self.jac_changed = false;
    }

    /// Writes into `self.jac` the system's own Jacobian at (t, x), or a finite-difference one
    /// (f0 = f(t, x)) over the active states `idx`.
    fn jacobian<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        x: &[f64; N],
        f0: &[f64; N],
        scale: &[f64; N],
        idx: &[usize],
    ) {
        // Zeroed once per Jacobian, as the hook's contract says, over the active columns, the
        // only ones anything writes: the others stay as they were, 0 (the FMU state stores
        // the whole array).
        for row in &mut self.jac {
            for &j in idx {
                row[j] = 0.0;
            }
        }
        self.stats.jacobians += 1;
        self.h_w = f64::NAN; // a new Jacobian: W is formed anew at the step's own h
        if sys.jacobian(t, x, &mut self.jac) {
            self.pack_jacobian(idx);
            return;
        }
        let mut xp = *x;
        let mut fp = [0.0; N];
        for &j in idx {
            let d = 1.5e-8 * x[j].abs().max(scale[j]);
            xp[j] = x[j] + d;
            sys.rhs(t, &xp, &mut fp);
            for i in 0..N {
                self.jac[i][j] = (fp[i] - f0[i]) / d;
            }
            xp[j] = x[j];
        }
        self.stats.rhs_evals += idx.len() as u64;
        self.pack_jacobian(idx);
    }

    /// ∂f/∂t at (t, x) by a forward difference, when f depends on t; over the active states
    /// `idx` only (the step reads no other entry).
    fn time_derivative<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        x: &[f64; N],
        f0: &[f64; N],
        idx: &[usize],
    ) -> Option<[f64; N]> {
        sys.time_dependent().then(|| {
            let d = 1.5e-8 * t.abs().max(1e-3);
            let mut fp = [0.0; N];
            sys.rhs(t + d, x, &mut fp);
            self.stats.rhs_evals += 1;
            let mut ft = [0.0; N];
            for &i in idx {
                ft[i] = (fp[i] - f0[i]) / d;
            }
            ft
        })
    }

    /// Stage `K` of a step of size h (W's factors in `self.lu`): u_K from the stages before
    /// it, which its inner loops, of constant length K, combine.
    fn stage<const K: usize, S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        x: &[f64; N],
        lin: &Linearization<'_, N>,
        h: f64,
        idx: &[usize],
        Stages { u, xs, rhs }: &mut Stages<N>,
    ) {
        let Transformed { a, c, .. } = &TRANSFORMED;
        let (h_gamma, inv_h) = (h * GAMMA, 1.0 / h);
        let f = if K == 0 {
            lin.f0
        } else {
            // The inactive states do not move: their arguments stay x (as `xs` holds them).
            for (r, &i) in idx.iter().enumerate() {
                let mut xi = x[i];
                for j in 0..K {
                    xi += a[K][j] * u[j][r];
                }
                xs[i] = xi;
            }
            sys.rhs(lin.t + ALPHA_SUM[K] * h, xs, rhs);
            self.stats.rhs_evals += 1;
            &*rhs
        };
        let (done, rest) = u.split_at_mut(K);
        let us = &mut rest[0];
        for (r, &i) in idx.iter().enumerate() {
            let mut v = f[i];
            let mut coupling = 0.0;
            for j in 0..K {
                coupling += c[K][j] * done[j][r];
            }
            v += coupling * inv_h;
            if let Some(ft) = &lin.f_t {
                v += GAMMA_SUM[K] * h * ft[i];
            }
            us[r] = h_gamma * v;
        }
        self.lu.solve(us); // by W⁻¹ once `step` formed it
    }

    /// One step of size h from x with linearisation `lin` and Jacobian `self.jac` (read packed),
    /// over the active states `idx`; writes the new state into `xn` and returns the scaled error
    /// norm, or None when the Newton matrix is singular.
    fn step<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        x: &[f64; N],
        lin: &Linearization<'_, N>,
        h: f64,
        idx: &[usize],
        xn: &mut [f64; N],
    ) -> Option<f64> {
        let scale = lin.scale;
        let jac = &self.jac_packed;
        let na = idx.len();
        // Steps near h_W keep it (with none, h_W is NaN and so is the ratio).
        let near = (h / self.h_w - 1.0).abs() <= REUSE_W;
        if near {
            self.w_age = self.w_age.saturating_add(1);
        } else {
            (self.h_w, self.w_age) = (h, 0);
        }
        let h_w = self.h_w;
        if self.lu_h.to_bits() != h_w.to_bits() {
            // Only the moving states enter the Newton matrix: the others have zero rows in J
            // and zero increments, so W is packed to its active block, into the scratch.
            let w = &mut self.lu.a;
            for (r, (w_row, j_row)) in w[..na].iter_mut().zip(jac).enumerate() {
                for (wc, &j) in w_row[..na].iter_mut().zip(&j_row[..na]) {
                    *wc = -h_w * GAMMA * j;
                }
                w_row[r] += 1.0;
            }
            self.lu_h = f64::NAN;
            if !self.lu.factor(na) {
                return None;
            }
            self.lu_h = h_w;
            self.lu_idx[..na].copy_from_slice(idx);
            self.lu_na = na;
        }
        if self.w_age >= W_AGE_FOR_INVERSE {
            self.lu.invert();
        }
        // W = I − h γ A with A = (h_W/h) J: I/(hγ) − A = W/(hγ), so u_i = hγ W⁻¹ (…).
        let mut st = Stages {
            u: [[0.0; N]; 4],
            xs: *x,
            rhs: [0.0; N],
        };
        self.stage::<0, S>(sys, x, lin, h, idx, &mut st);
        self.stage::<1, S>(sys, x, lin, h, idx, &mut st);
        self.stage::<2, S>(sys, x, lin, h, idx, &mut st);
        self.stage::<3, S>(sys, x, lin, h, idx, &mut st);
        let u = &st.u;
        let Transformed { m, e: e_w, .. } = &TRANSFORMED;
        // The inactive states stay bit-for-bit x.
        *xn = *x;
        let mut err = 0.0;
        for (r, &i) in idx.iter().enumerate() {
            let (mut inc, mut e) = (0.0, 0.0);
            for (s, us) in u.iter().enumerate() {
                inc += m[s] * us[r];
                e += e_w[s] * us[r];
            }
            xn[i] += inc;
            let sc = self.rtol * (scale[i] + x[i].abs().max(xn[i].abs()));
            err += (e / sc).powi(2);
        }
        Some((err / na.max(1) as f64).sqrt())
    }

    /// Integrates `sys` from (t, x) to `t_end`, switching modes on the way; `log` hears of
    /// every switch. On failure (t, x) hold the last good point.
    pub fn integrate<S: HybridSystem<N>>(
        &mut self,
        sys: &mut S,
        t: &mut f64,
        x: &mut [f64; N],
        t_end: f64,
        log: &mut EventLog,
    ) -> Result<(), IntegrationFailure> {
        let scale = sys.scale();
        // The moving states, packed once: the active set is fixed within a configuration (a
        // settle switches modes, not states).
        let active = sys.active();
        let mut packed = [0usize; N];
        let mut na = 0;
        for i in (0..N).filter(|&i| active[i]) {
            packed[na] = i;
            na += 1;
        }
        let idx = &packed[..na];
        // The packed copy is current unless the Jacobian was replaced or the states changed.
        if self.jac_changed || self.lu_na != na || self.lu_idx[..na] != *idx {
            self.pack_jacobian(idx);
        }
        // Counts a mode switch and tells the listener.
        let record = |switch: Option<S::Switch>, t: f64, stats: &mut Stats, log: &mut EventLog| {
            if let Some(what) = switch {
                stats.events += 1;
                if let Some(l) = log.as_mut() {
                    l(t, &what.to_string());
                }
            }
        };
        let mut f0 = [0.0; N];
        let first = sys.settle_and_rhs(*t, x, &mut f0);
        record(first, *t, &mut self.stats, log);
        self.stats.rhs_evals += 1;
        // The kinks' sides at the step's start: a step that ends with one changed is cut there.
        let mut sides = kink_sides(sys, x);
        // f0 is f at (t, x) when it is already known there: after the first settle, and at
        // the end of an accepted step (f_end, copied once the step's linearisation is done).
        let mut f_here = true;
        let (mut f_end, mut xn) = ([0.0; N], [0.0; N]);
        let mut steps = 0u64;
        let span = (t_end - *t).max(0.0);
        let budget = self.max_steps + (self.max_steps_per_second * span) as u64;
        let eps_t = 1e-12 * t_end.abs().max(1.0);
        // The longest step the next one can be: the cap, or the span of a call (the master's
        // communication step, which steps land on).
        let cap = self.h_max.min(span.max(eps_t));
        while t_end - *t > eps_t {
            if !std::mem::take(&mut f_here) {
                sys.rhs(*t, x, &mut f0);
                self.stats.rhs_evals += 1;
            }
            if f0.iter().any(|v| !v.is_finite()) {
                return Err(IntegrationFailure {
                    message: format!("non-finite derivative at t = {t} s, state {x:?}"),
                });
            }
            let aged = self.jac_age >= MAX_JACOBIAN_AGE;
            let mut fresh = self.jac_age == 0 || aged;
            if self.explicit {
                // No Jacobian: the explicit steps neither form nor retry with one.
            } else if fresh {
                self.jacobian(sys, *t, x, &f0, &scale, idx);
                self.jac_age = 1;
                // Not stiff at the step the tolerance allows, and that step shorter than the
                // communication step (the explicit method's higher order can make it longer):
                // the explicit method takes over. Only a Jacobian renewed for its age says so:
                // at a start, after a switch of modes, h is a guess or the transient ahead
                // stiff (the explicit method at rtol 1e-6 put the first stick-slip reversal
                // of the default experiment 8.8e-8 s off where ROS34PW2 has it to 6.7e-9 s).
                let h_next = self.h.min(self.h_max).min(t_end - *t);
                if self.switching
                    && aged
                    && self.h < cap
                    && h_next * spectral_radius(&self.jac_packed, na) <= EXPLICIT_STABLE
                {
                    (self.explicit, self.implicit_votes, self.calm_steps) = (true, 0, 0);
                }
            } else {
                self.jac_age += 1;
            }
            let f_t = if self.explicit {
                None // the explicit stages evaluate f at their own times
            } else {
                self.time_derivative(sys, *t, x, &f0, idx)
            };
            let lin = Linearization {
                t: *t,
                f0: &f0,
                f_t,
                scale: &scale,
            };
            // The last rejected step size: a retry is always smaller (snapping to the end of
            // the step could otherwise restore the size just rejected, forever).
            let mut rejected_h = f64::INFINITY;
            loop {
                let remaining = t_end - *t;
                let mut h = self.h.min(self.h_max);
                if h >= remaining - eps_t {
                    h = remaining;
                } else if h > 0.5 * remaining {
                    h = 0.5 * remaining; // two even steps instead of a sliver at the end
                }
                if h >= rejected_h {
                    h = self.h.min(self.h_max);
                }
                if h < 1e-14 * t.abs().max(1.0) {
                    return Err(IntegrationFailure {
                        message: format!("step size underflow (h = {h:e} s) at t = {t} s"),
                    });
                }
                // The explicit step evaluates its last stage at the step's end: that is the
                // end's derivative and events, should the step be accepted.
                let (attempt, g_known, (stiffness, lag)) = if self.explicit {
                    let dp = &mut self.dp;
                    let n = dopri::stages(sys, *t, x, lin.f0, h, idx, dp, &mut xn);
                    let g = sys.rhs_and_max_event(*t + h, &xn, &mut f_end);
                    self.stats.rhs_evals += n + 1;
                    let (err, stiff, lag) = self.explicit_error(x, &xn, &f_end, &lin, h, idx);
                    (Some(err), Some(g), (stiff, lag))
                } else {
                    (self.step(sys, x, &lin, h, idx, &mut xn), None, (0.0, 0.0))
                };
                let size_factor = if self.explicit {
                    dopri::size_factor
                } else {
                    size_factor
                };
                let ok = attempt.filter(|e| e.is_finite() && sys.admissible(&xn));
                steps += 1; // every attempt counts against the budget
                if steps > budget {
                    return Err(over_budget(budget, span));
                }
                if !self.explicit && !fresh && ok.is_none_or(|e| e > FRESH_JACOBIAN_ERROR) {
                    // Retry the same step with a fresh Jacobian before shrinking it.
                    self.stats.rejected += 1;
                    self.jacobian(sys, *t, x, lin.f0, &scale, idx);
                    self.jac_age = 1;
                    fresh = true;
                    continue;
                }
                let Some(err) = ok else {
                    self.stats.rejected += 1;
                    self.h = 0.25 * h;
                    rejected_h = h;
                    continue;
                };
                if err > 1.0 {
                    self.stats.rejected += 1;
                    self.h = h * size_factor(err).max(0.2);
                    rejected_h = h;
                    // A step across a kink fails on it: end the step at the kink instead, if
                    // the step to there meets the tolerance (a failure far beyond it is the
                    // Jacobian's or the size's, not the kink's).
                    let turned = turned_kinks(sys, &xn, sides);
                    if err <= FRESH_JACOBIAN_ERROR && turned != 0 {
                        let kinks = (sides, turned);
                        let (tau, xe, tries, _, err_tau) =
                            self.locate(sys, x, &lin, (h, &xn, err), idx, kinks, false);
                        steps += tries;
                        if err_tau <= 1.0 && sys.admissible(&xe) {
                            self.stats.steps += 1;
                            self.stats.explicit_steps += u64::from(self.explicit);
                            self.stats.kinks += 1;
                            *t += tau;
                            *x = xe;
                            self.jac_age = 0;
                            sides = kink_sides(sys, x);
                            break;
                        }
                    }
                    continue;
                }
                self.stats.steps += 1;
                let grow = if err > 0.0 {
                    size_factor(err).clamp(0.2, 5.0)
                } else {
                    5.0
                };
                // The derivative at the step's end comes with its events: the next step's f0.
                let g_end = g_known.unwrap_or_else(|| {
                    self.stats.rhs_evals += 1;
                    sys.rhs_and_max_event(*t + h, &xn, &mut f_end)
                });
                if self.explicit {
                    self.stats.explicit_steps += 1;
                    // Step after step that the implicit method takes as well, and at less
                    // cost: stiff (the next step, at the size the error asks for, beyond the
                    // stability boundary, where rejections hold it) or landing on the
                    // communication point far more accurately than asked (the order-3
                    // method takes the same step there, with fewer evaluations).
                    let h_next = (h * grow).min(cap);
                    let stiff = h_next * stiffness / h > STIFF_LIMIT;
                    let stalled = lag > STALLED_LAG;
                    let capped = h >= remaining - eps_t && err < OVERACCURATE;
                    // A step held at the boundary hovers about it: only a run of steps clear
                    // of it (DOPRI5's six) clears the votes.
                    if stiff || capped || stalled {
                        let votes = if stalled { STALLED_VOTES } else { 1 };
                        (self.implicit_votes, self.calm_steps) = (self.implicit_votes + votes, 0);
                    } else {
                        self.calm_steps += 1;
                        if self.calm_steps >= CALM_STEPS {
                            self.implicit_votes = 0;
                        }
                    }
                }
                // Applied once the step is done: a location below takes its trial steps with
                // the method (and linearisation) the step was taken with.
                let to_implicit = self.explicit && self.implicit_votes >= IMPLICIT_VOTES;
                let turned = turned_kinks(sys, &xn, sides);
                if g_end > 0.0 || turned != 0 {
                    let events = g_end > 0.0;
                    let kinks = (sides, turned);
                    let (tau, xe, tries, switched, _) =
                        self.locate(sys, x, &lin, (h, &xn, err), idx, kinks, events);
                    steps += tries; // the location's trial steps count against the budget
                    *t += tau;
                    *x = xe;
                    if switched {
                        let switch = sys.settle(*t, x);
                        record(switch, *t, &mut self.stats, log);
                        self.h = h.max(1e-9);
                        self.explicit = false; // the new mode's transient may be stiff
                    } else {
                        self.stats.kinks += 1;
                        self.h = h;
                    }
                    // The mode, or the character of the equations at a kink, changed: so did
                    // the Jacobian.
                    self.jac_age = 0;
                    sides = kink_sides(sys, x);
                } else {
                    *t += h;
                    *x = xn;
                    self.h = h * grow;
                    f_here = true;
                }
                if to_implicit {
                    (self.explicit, self.implicit_votes, self.jac_age) = (false, 0, 0);
                }
                break;
            }
            if f_here {
                f0 = f_end;
            }
        }
        *t = t_end;
        Ok(())
    }

    /// A step of the method in use (a location's trial), its own seventh stage included for
    /// the explicit method: the new state in `xn` and the error norm, or None (singular W).
    fn trial<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        x: &[f64; N],
        lin: &Linearization<'_, N>,
        h: f64,
        idx: &[usize],
        xn: &mut [f64; N],
    ) -> Option<f64> {
        if !self.explicit {
            return self.step(sys, x, lin, h, idx, xn);
        }
        let mut k7 = [0.0; N];
        self.stats.rhs_evals += dopri::stages(sys, lin.t, x, lin.f0, h, idx, &mut self.dp, xn) + 1;
        sys.rhs(lin.t + h, xn, &mut k7);
        Some(self.explicit_error(x, xn, &k7, lin, h, idx).0)
    }

    /// The error norm, stiffness estimate and lag ([`dopri::error_and_stiffness`]) of the
    /// explicit step from x to xn whose stages are in `self.dp`, given its seventh stage
    /// k7 = f(t + h, xn).
    fn explicit_error(
        &self,
        x: &[f64; N],
        xn: &[f64; N],
        k7: &[f64; N],
        lin: &Linearization<'_, N>,
        h: f64,
        idx: &[usize],
    ) -> (f64, f64, f64) {
        dopri::error_and_stiffness(x, xn, lin.f0, &self.dp, k7, h, idx, lin.scale, self.rtol)
    }

    /// Finds the first zero crossing of the kink functions `(sides, turned)` (their sides at
    /// `x`, and those turned at the step's end) and, if `events` (one is positive at the
    /// step's end), of the event functions, within the step
    /// `(h, x_h, err_h)` from `x` (active states `idx`): its size, end state and error norm.
    /// Returns the step length just past the crossing, the state there (an event or a turned
    /// kink function is positive), the trial steps taken, whether an event function is
    /// positive there (a mode switch, not a kink alone) and the error norm of that step
    /// (infinite if it failed).
    #[allow(clippy::too_many_arguments)]
    fn locate<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        x: &[f64; N],
        lin: &Linearization<'_, N>,
        (h, x_h, err_h): (f64, &[f64; N], f64),
        idx: &[usize],
        (sides, turned): (u64, u64),
        events: bool,
    ) -> (f64, [f64; N], u64, bool, f64) {
        let mut tries = 0u64;
        // The largest event function (if they count), and the largest of it and the turned
        // kink functions. Kinks alone are iterated on alone: the event functions' scale would
        // flatten the secant.
        let crossing = |tau: f64, xt: &[f64; N]| {
            let g = if events {
                max_event(sys, lin.t + tau, xt)
            } else {
                f64::NEG_INFINITY
            };
            (g, g.max(kink_crossing(sys, xt, sides, turned)))
        };
        // A mode switch needs its time to ~1e-10 of the step; a kink only needs no step to
        // straddle it (its error goes with the square of the miss).
        let tol = if events { 1e-10 } else { KINK_LOCATION };
        let at = |tau: f64, me: &mut Self| -> Option<([f64; N], (f64, f64), f64)> {
            let mut xn = [0.0; N];
            let err = me.trial(sys, x, lin, tau, idx, &mut xn)?;
            Some((xn, crossing(tau, &xn), err))
        };
        let (mut lo, mut g_lo) = (0.0, crossing(0.0, x).1.min(0.0));
        let mut hi = h;
        let (mut x_hi, (mut event_hi, mut g_hi), mut err_hi) = (*x_h, crossing(h, x_h), err_h);
        let mut side = 0i8;
        // Events need the time, not the state, resolved finely: `tol` of the step or 1e-13 s.
        for _ in 0..60 {
            if hi - lo <= (tol * h).max(1e-13) {
                break;
            }
            let mut tau = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
            if !(tau > lo && tau < hi) {
                tau = 0.5 * (lo + hi);
            }
            tries += 1;
            let Some((xt, (event, g), err)) = at(tau, self) else {
                break;
            };
            if g > 0.0 {
                (hi, x_hi, g_hi, event_hi, err_hi) = (tau, xt, g, event, err);
                if side == 1 {
                    g_lo *= 0.5;
                }
                side = 1;
            } else {
                (lo, g_lo) = (tau, g);
                if side == -1 {
                    g_hi *= 0.5;
                }
                side = -1;
            }
        }
        (hi, x_hi, tries, event_hi > 0.0, err_hi)
    }
}

/// The spectral radius of the leading n×n block of `a`, estimated by 24 power iterations:
/// ‖Aᵏv‖^(1/k) tends to ρ(A) for almost every start v, a dominant complex pair included.
fn spectral_radius<const N: usize>(a: &[[f64; N]; N], n: usize) -> f64 {
    const ITERATIONS: usize = 24;
    let mut v = [1.0; N];
    let mut log_growth = 0.0;
    for _ in 0..ITERATIONS {
        let mut w = [0.0; N];
        for (wi, row) in w[..n].iter_mut().zip(a) {
            *wi = row[..n].iter().zip(&v[..n]).map(|(r, x)| r * x).sum();
        }
        let norm = w[..n].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if !(norm > 0.0 && norm.is_finite()) {
            return if norm == 0.0 { 0.0 } else { f64::INFINITY };
        }
        log_growth += Real::ln(norm);
        for (vi, wi) in v[..n].iter_mut().zip(&w[..n]) {
            *vi = wi / norm;
        }
    }
    Real::exp(log_growth / ITERATIONS as f64)
}

/// The step-size ratio that would bring the error norm `err` of an order-2 estimate to 0.9³
/// of the tolerance: 0.9 err^(−1/3).
fn size_factor(err: f64) -> f64 {
    0.9 * inv_cbrt(err)
}

/// x^(−1/3) for x > 0 to a few ulp (measured 3.3e-16): a first guess from the
/// exponent bits, then four Newton steps on y⁻³ = x, each of which squares the relative
/// error — a fifth of the cost of libm's correctly rounded cbrt and a division.
fn inv_cbrt(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return libm::cbrt(x).recip();
    }
    // log2 y = −(log2 x)/3 on the bits, which are ≈ 2^52 (log2 + 1023 − 0.045).
    const MAGIC: u64 = (4.0 / 3.0 * 4_503_599_627_370_496.0 * (1023.0 - 0.045_046_5)) as u64;
    let mut y = f64::from_bits(MAGIC - x.to_bits() / 3);
    let third = x / 3.0;
    for _ in 0..4 {
        y *= 4.0 / 3.0 - third * y * y * y;
    }
    y
}

fn over_budget(budget: u64, span: f64) -> IntegrationFailure {
    IntegrationFailure {
        message: format!(
            "more than {budget} internal step attempts for {span} s of simulated time (the step budget)"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The trait's methods for a test system without modes or limits, unit scales.
    macro_rules! without_modes {
        ($n:literal) => {
            fn events(&self, _t: f64, _x: &[f64; $n], _g: &mut dyn FnMut(f64)) {}
            type Switch = String;
            fn settle(&mut self, _t: f64, _x: &mut [f64; $n]) -> Option<String> {
                None
            }
            fn admissible(&self, _x: &[f64; $n]) -> bool {
                true
            }
            fn scale(&self) -> [f64; $n] {
                [1.0; $n]
            }
        };
    }

    #[test]
    fn the_spectral_radius_is_estimated_by_power_iterations() {
        // Eigenvalues −1 ± 40i (a lightly damped oscillation, |λ| ≈ 40), −3 and −1e-3;
        // non-normal: the oscillation in scaled coordinates, one state driven by another.
        let mut a = [[0.0; 4]; 4];
        (a[0][0], a[0][1], a[1][0], a[1][1]) = (-1.0, 400.0, -4.0, -1.0);
        (a[2][2], a[2][0], a[3][3]) = (-3.0, 50.0, -1e-3);
        let rho = spectral_radius(&a, 4);
        let exact = 1f64.hypot(40.0);
        assert!((rho / exact - 1.0).abs() < 0.15, "{rho} vs {exact}");
        assert_eq!(
            spectral_radius(&[[0.0, 1.0], [0.0, 0.0]], 2),
            0.0,
            "nilpotent"
        );
    }

    #[test]
    fn the_inverse_cube_root_is_cbrts_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for k in -3_000..=3_000 {
            let x = 10f64.powf(k as f64 / 500.0);
            worst = worst.max((inv_cbrt(x) * x.cbrt() - 1.0).abs());
        }
        assert!(worst < 1e-15, "{worst}");
        assert_eq!(inv_cbrt(0.0), f64::INFINITY);
        assert!(inv_cbrt(f64::NAN).is_nan());
    }

    /// Stiff linear test problem with a known solution, and a bouncing ball for events.
    struct Linear;
    impl HybridSystem<2> for Linear {
        fn rhs(&self, _t: f64, x: &[f64; 2], dx: &mut [f64; 2]) {
            dx[0] = -1e4 * (x[0] - x[1]);
            dx[1] = -x[1];
        }
        without_modes!(2);
    }

    #[test]
    fn converges_at_third_order_on_a_stiff_problem() {
        let mut errs = Vec::new();
        for rtol in [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9] {
            let mut s = Rosenbrock::new(rtol);
            let (mut t, mut x) = (0.0, [1.0, 1.0]);
            s.integrate(&mut Linear, &mut t, &mut x, 2.0, &mut None)
                .unwrap();
            errs.push((x[1] - (-2.0f64).exp()).abs());
            assert!(s.stats.steps < 2000, "{:?}", s.stats);
        }
        assert!(errs[2] < errs[1] && errs[1] < errs[0], "{errs:?}");
        assert!(errs[2] < 1e-8, "{errs:?}");
    }

    /// A spring that stiffens k-fold beyond x = 1/2 (a hinge in the force, as a chamber's
    /// pressure turns at its cavitation knee), with the hinge declared as a kink or not.
    struct HingedSpring {
        declared: bool,
    }
    impl HybridSystem<2> for HingedSpring {
        fn rhs(&self, _t: f64, x: &[f64; 2], dx: &mut [f64; 2]) {
            dx[0] = x[1];
            dx[1] = -x[0] - 24.0 * (x[0] - 0.5).max(0.0);
        }
        fn kinks(&self, x: &[f64; 2], g: &mut dyn FnMut(f64)) {
            if self.declared {
                g(x[0] - 0.5);
            }
        }
        without_modes!(2);
    }

    /// The hinged spring's exact state at t from x = 0, v = 1, and its period: x = sin θ on
    /// the soft side, entering the stiff side (angular frequency 5 about x_e = 12/25) at
    /// θ = π/6 and leaving it, by symmetry, at θ = 5π/6 with the speed it came with.
    fn hinged_spring_exact(t: f64) -> ([f64; 2], f64) {
        use std::f64::consts::PI;
        let (v_in, x_e) = ((PI / 6.0).cos(), 12.0 / 25.0);
        // x − x_e = A sin(5s + φ) with A sin φ = 1/2 − x_e, 5 A cos φ = v_in.
        let (a, phase) = (
            (0.5f64 - x_e).hypot(v_in / 5.0),
            (0.5f64 - x_e).atan2(v_in / 5.0),
        );
        let t_stiff = (PI - 2.0 * phase) / 5.0;
        let period = t_stiff + 4.0 * PI / 3.0;
        if t < PI / 6.0 {
            return ([t.sin(), t.cos()], period);
        }
        let tau = (t - PI / 6.0).rem_euclid(period);
        let x = if tau < t_stiff {
            let w = 5.0 * tau + phase;
            [x_e + a * w.sin(), 5.0 * a * w.cos()]
        } else {
            let theta = 5.0 * PI / 6.0 + (tau - t_stiff);
            [theta.sin(), theta.cos()]
        };
        (x, period)
    }

    #[test]
    fn a_declared_kink_ends_a_step_and_keeps_the_order() {
        // Three periods: the hinge is crossed six times, inwards and outwards.
        let period = hinged_spring_exact(0.0).1;
        let t_end = std::f64::consts::PI / 6.0 + 3.0 * period - 0.1;
        let exact = hinged_spring_exact(t_end).0;
        let run = |declared: bool, rtol: f64| {
            let mut s = Rosenbrock::new(rtol);
            s.h_max = 1.0; // the steps the accuracy allows, not the FMU's cap
            let (mut t, mut x) = (0.0, [0.0, 1.0]);
            s.integrate(
                &mut HingedSpring { declared },
                &mut t,
                &mut x,
                t_end,
                &mut None,
            )
            .unwrap();
            let err = (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs());
            (err, s.stats)
        };
        for rtol in [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9] {
            let (err_k, st_k) = run(true, rtol);
            let (_, st_u) = run(false, rtol);
            assert_eq!(st_k.kinks, 6, "{st_k:?}");
            assert_eq!(st_u.kinks, 0, "{st_u:?}");
            // With the hinge located, the error is proportional to the tolerance (measured
            // 41–47 × rtol from 1e-4 to 1e-9; undeclared it scatters from 7 to 56 × rtol), and
            // a step that would straddle it is cut there instead of rejected (measured 33–52
            // rejections against 60–99).
            assert!(
                (20.0..100.0).contains(&(err_k / rtol)),
                "rtol {rtol}: error {err_k:e}"
            );
            assert!(
                st_k.rejected < st_u.rejected,
                "rtol {rtol}: {st_k:?} {st_u:?}"
            );
        }
    }

    /// x' = −k(t) (x − cos t) − sin t, solution x = cos t: stiff (k = 1e5) only for
    /// 1 ≤ t < 2, mild (k = 1) before and after.
    struct StiffInTheMiddle;
    impl HybridSystem<1> for StiffInTheMiddle {
        fn rhs(&self, t: f64, x: &[f64; 1], dx: &mut [f64; 1]) {
            let k = if (1.0..2.0).contains(&t) { 1e5 } else { 1.0 };
            dx[0] = -k * (x[0] - t.cos()) - t.sin();
        }
        fn time_dependent(&self) -> bool {
            true
        }
        without_modes!(1);
    }

    #[test]
    fn switching_takes_the_explicit_method_where_the_problem_is_not_stiff() {
        // The hinged spring is not stiff: most steps are explicit, the error is proportional
        // to the tolerance, and fewer steps than ROS34PW2 alone take.
        let period = hinged_spring_exact(0.0).1;
        let t_end = std::f64::consts::PI / 6.0 + 3.0 * period - 0.1;
        let exact = hinged_spring_exact(t_end).0;
        for rtol in [1e-5, 1e-7, 1e-9] {
            let run = |s: &mut Rosenbrock<2>| {
                s.h_max = 1.0;
                let (mut t, mut x) = (0.0, [0.0, 1.0]);
                let mut sys = HingedSpring { declared: true };
                s.integrate(&mut sys, &mut t, &mut x, t_end, &mut None)
                    .unwrap();
                (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs())
            };
            let mut sw = Rosenbrock::new(rtol).switching();
            let err = run(&mut sw);
            let mut ros = Rosenbrock::new(rtol);
            run(&mut ros);
            // Implicit for the start's MAX_JACOBIAN_AGE steps (its step size is a guess) and
            // where h·ρ(J) > 2 on the stiff side at a Jacobian's renewal; explicit for most.
            let st = sw.stats;
            assert!(st.explicit_steps * 2 >= st.steps && st.kinks == 6, "{st:?}");
            assert!(st.steps < ros.stats.steps, "{st:?} {:?}", ros.stats);
            assert!(err < 100.0 * rtol, "rtol {rtol}: {err:e}");
        }
    }

    #[test]
    fn switching_turns_implicit_where_the_problem_is_stiff_and_back() {
        let mut s = Rosenbrock::new(1e-6).switching();
        s.h_max = 1.0;
        let (mut t, mut x) = (0.0, [1.0]);
        let mut counts = Vec::new();
        for t_end in [1.0, 2.0, 4.0] {
            let before = s.stats;
            s.integrate(&mut StiffInTheMiddle, &mut t, &mut x, t_end, &mut None)
                .unwrap();
            assert!((x[0] - t_end.cos()).abs() < 1e-5, "t {t_end}: {x:?}");
            counts.push((
                s.stats.steps - before.steps,
                s.stats.explicit_steps - before.explicit_steps,
            ));
        }
        let [(n0, e0), (n1, e1), (n2, e2)] = counts[..] else {
            unreachable!()
        };
        // Mild: explicit after the start's MAX_JACOBIAN_AGE implicit steps. Stiff: implicit
        // within the first few steps (λh = 1e5·h would hold the explicit method to h < 3e-5 s,
        // 3·10⁴ steps). Mild again: explicit from the Jacobian's renewal on, within
        // MAX_JACOBIAN_AGE steps.
        let settle = MAX_JACOBIAN_AGE as u64 + 1;
        assert!(e0 > 0 && e0 + settle >= n0, "{counts:?}");
        assert!(n1 < 2_000 && e1 < 60, "{counts:?}");
        assert!(
            e2 > 0 && e2 + MAX_JACOBIAN_AGE as u64 + 1 >= n2,
            "{counts:?}"
        );
    }

    #[test]
    fn the_scratch_factors_never_change_a_step() {
        // Two solvers with the same public state (h, h_W, Jacobian and its age) but different
        // scratch take bit-identical steps: the factors of W are a function of that state.
        // Uneven communication intervals make steps near h_W start a new integrate call.
        let mut a = Rosenbrock::new(1e-6);
        let (mut t, mut x) = (0.0, [1.0, 1.0]);
        a.integrate(&mut Linear, &mut t, &mut x, 0.05, &mut None)
            .unwrap();
        let mut b = a.clone();
        let (mut tb, mut xb) = (0.0, [0.3, -2.0]);
        b.integrate(&mut Linear, &mut tb, &mut xb, 0.7, &mut None)
            .unwrap(); // other factors in b's scratch
        (b.h, b.h_w, b.w_age, b.jac_age) = (a.h, a.h_w, a.w_age, a.jac_age);
        b.set_jac(a.jac);
        let (mut reused, mut inverted, mut tb, mut xb) = (0, 0, t, x);
        for k in 1..200 {
            let t_end = 0.05 + 0.01 * k as f64 + 1e-3 * (k % 7) as f64;
            let before = a.stats.steps;
            let h_w = a.h_w;
            a.integrate(&mut Linear, &mut t, &mut x, t_end, &mut None)
                .unwrap();
            b.integrate(&mut Linear, &mut tb, &mut xb, t_end, &mut None)
                .unwrap();
            assert_eq!(x.map(f64::to_bits), xb.map(f64::to_bits), "interval {k}");
            reused += usize::from(a.stats.steps > before && a.h_w == h_w);
            inverted += usize::from(a.w_age >= W_AGE_FOR_INVERSE);
        }
        assert!(reused > 10, "W carried into the next call {reused} times");
        assert!(inverted > 10, "W⁻¹ in use at the end of {inverted} calls");
    }

    /// A decaying state beside one that does not move in this configuration.
    struct Frozen;
    impl HybridSystem<2> for Frozen {
        fn rhs(&self, _t: f64, x: &[f64; 2], dx: &mut [f64; 2]) {
            *dx = [-x[0], 0.0];
        }
        without_modes!(2);
        fn active(&self) -> [bool; 2] {
            [true, false]
        }
    }

    #[test]
    fn leaves_the_inactive_states_bit_for_bit() {
        let mut s = Rosenbrock::new(1e-8);
        let (mut t, mut x) = (0.0, [1.0, -0.0]);
        s.integrate(&mut Frozen, &mut t, &mut x, 1.0, &mut None)
            .unwrap();
        assert!((x[0] - (-1.0f64).exp()).abs() < 1e-7, "{x:?}");
        // Not even x + 0 (which would turn −0 into +0): the step never touches it.
        assert_eq!(x[1].to_bits(), (-0.0f64).to_bits());
    }

    /// Falls under gravity onto a floor and stops there (inelastic), like an end stop.
    struct Drop {
        landed: bool,
    }
    impl HybridSystem<2> for Drop {
        fn rhs(&self, _t: f64, x: &[f64; 2], dx: &mut [f64; 2]) {
            if self.landed {
                *dx = [0.0, 0.0];
            } else {
                *dx = [x[1], -9.81];
            }
        }
        fn events(&self, _t: f64, x: &[f64; 2], g: &mut dyn FnMut(f64)) {
            if !self.landed {
                g(-x[0]);
            }
        }
        type Switch = String;
        fn settle(&mut self, _t: f64, x: &mut [f64; 2]) -> Option<String> {
            if !self.landed && x[0] < 0.0 {
                self.landed = true;
                *x = [0.0, 0.0];
                return Some("landed".into());
            }
            None
        }
        fn admissible(&self, _x: &[f64; 2]) -> bool {
            true
        }
        fn scale(&self) -> [f64; 2] {
            [1.0, 1.0]
        }
    }

    #[test]
    fn locates_an_impact_in_time() {
        let mut s = Rosenbrock::new(1e-8);
        let mut sys = Drop { landed: false };
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        let mut when = 0.0;
        let mut log = |te: f64, _: &str| when = te;
        s.integrate(&mut sys, &mut t, &mut x, 2.0, &mut Some(&mut log))
            .unwrap();
        let exact = (2.0 / 9.81f64).sqrt();
        assert!((when - exact).abs() < 1e-9, "{when} vs {exact}");
        assert_eq!(x, [0.0, 0.0]);
        assert_eq!(s.stats.events, 1);
    }

    /// dx/dt = 1 where the states past a limit just short of the end are inadmissible.
    struct Wall;
    impl HybridSystem<1> for Wall {
        fn rhs(&self, _t: f64, _x: &[f64; 1], dx: &mut [f64; 1]) {
            dx[0] = 1.0;
        }
        fn events(&self, _t: f64, _x: &[f64; 1], _g: &mut dyn FnMut(f64)) {}
        type Switch = String;
        fn settle(&mut self, _t: f64, _x: &mut [f64; 1]) -> Option<String> {
            None
        }
        fn admissible(&self, x: &[f64; 1]) -> bool {
            x[0] <= 1.0 - 1.1e-12
        }
        fn scale(&self) -> [f64; 1] {
            [1.0]
        }
    }

    #[test]
    fn a_rejected_last_sliver_of_a_step_is_retried_smaller_not_forever() {
        // Fuzzing found the end-of-step snap restoring the rejected size: an endless loop.
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut s = Rosenbrock::new(1e-6);
            let t0 = 1.0 - 1.2e-12;
            let (mut t, mut x) = (t0, [t0]);
            let r = s.integrate(&mut Wall, &mut t, &mut x, 1.0, &mut None);
            let _ = tx.send((r.is_ok(), s.stats.rejected));
        });
        let (ok, rejected) = rx
            .recv_timeout(std::time::Duration::from_secs(20))
            .expect("integrate returned");
        assert!(
            !ok && (2..100).contains(&rejected),
            "ok = {ok}, {rejected} rejections"
        );
    }
}
