//! The vibrating bottom wall and exact prediction of a sphere's next contact with it.
//!
//! The sonotrode's surface is the plane z = s(t). Both waveforms move between −A and +A
//! and are cut at their extrema into *ramps* (half periods) `k`, on which
//! θ = 2π f t + φ runs from kπ to (k + 1)π:
//!
//! - `triangle` (the paper's symmetric saw-tooth, §2.1): on ramp k, s = ∓A ± 4Af (t − t_k),
//!   rising on even ramps, falling on odd ones. The gap to a sphere on its parabola is a
//!   quadratic on each ramp, solved exactly.
//! - `sine`: s = −A cos θ. On each ramp s''' = −Aω³ sin θ has a fixed sign, so the gap's
//!   second derivative is monotone; splitting the ramp at the roots of g'' and then g'
//!   leaves pieces on which the gap is monotone, where bisection is guaranteed to find
//!   the first root to the last bit.
//!
//! Contacts are only possible while the sphere's centre is inside the *band* the plate
//! sweeps, z ≤ σ/2 + A. The predictor jumps straight to the band by solving the parabola,
//! then walks ramps only while the sphere is inside it. A flying sphere therefore costs
//! no event, and no work, per vibration period.
//!
//! With an amplitude profile ([`crate::amplitude`]) the plate's height under a sphere is
//! A₀ P(x, y) w(t): the band's top is σ/2 + A₀ max P, and on each ramp the gap along the
//! sphere's path is solved as the quartic [`Amplitude::contact_on_ramp`] builds (triangle),
//! or by the certified search of [`Amplitude::sine_contact_on_ramp`] (sine).

use crate::amplitude::{Amplitude, Path, Ramp};
use crate::config::{Config, ConfigError, Sonotrode, Waveform};
use crate::math::first_entry;

/// The sonotrode's motion, with the constants the predictor needs.
#[derive(Clone, Debug)]
pub struct Plate {
    /// A₀, m: the amplitude at the face's centre (everywhere, without a profile).
    amplitude: f64,
    /// The largest amplitude over the face, A₀ max P: the band's half-height. A₀ itself
    /// without a profile.
    band: f64,
    /// The amplitude's variation over the face, if any.
    profile: Option<Amplitude>,
    frequency: f64,
    /// φ / 2π.
    phase_cycles: f64,
    waveform: Waveform,
    /// ω = 2π f.
    omega: f64,
    /// Start of ramp [`HORIZON_RAMP`]: no contact is predicted from there on.
    horizon: f64,
}

/// A sphere's vertical motion: z(t) = z + vz (t − t0) − ½ g (t − t0)².
#[derive(Clone, Copy, Debug)]
pub struct Vertical {
    pub z: f64,
    pub vz: f64,
    pub t0: f64,
    pub g: f64,
}

impl Vertical {
    #[inline(always)]
    fn at(&self, t: f64) -> (f64, f64) {
        let dt = t - self.t0;
        (self.z + (self.vz - 0.5 * self.g * dt) * dt, self.vz - self.g * dt)
    }
}

/// Guard against an endless ramp walk; a sphere inside the band meets the plate within
/// one period, so this is never reached by a consistent state.
const MAX_RAMPS: usize = 1 << 20;

/// Ramps beyond this index are never reached: a validated run passes fewer than 2^40
/// (`Config::validate`), and ramp indices up to here are exact in f64 and far from
/// overflowing i64. A contact predicted past it is a contact that never happens.
const HORIZON_RAMP: i64 = 1 << 50;

impl Plate {
    /// The plate of a uniform face (the paper's): `s` alone.
    pub fn new(s: &Sonotrode) -> Plate {
        let mut plate = Plate {
            amplitude: s.amplitude_m,
            band: s.amplitude_m,
            profile: None,
            frequency: s.frequency_hz,
            phase_cycles: s.phase_rad / std::f64::consts::TAU,
            waveform: s.waveform,
            omega: std::f64::consts::TAU * s.frequency_hz,
            horizon: f64::INFINITY,
        };
        plate.horizon = plate.ramp_start(HORIZON_RAMP);
        plate
    }

    /// The plate of a configuration, with its amplitude profile over the face
    /// (`sonotrode.profile`), refused as [`Amplitude::of`] refuses it.
    pub fn of(config: &Config) -> Result<Plate, ConfigError> {
        let mut plate = Plate::new(&config.sonotrode);
        if let Some(a) = Amplitude::of(&config.sonotrode.profile, &config.domain, config.shot.diameter_m)? {
            plate.band = plate.amplitude * a.max;
            plate.profile = Some(a);
        }
        Ok(plate)
    }

    /// The amplitude profile, if the face has one.
    pub fn profile(&self) -> Option<&Amplitude> {
        self.profile.as_ref()
    }

    /// The largest amplitude over the face, m (A₀ without a profile).
    pub fn peak_amplitude(&self) -> f64 {
        self.band
    }

    /// [`Plate::peak_amplitude`] of a configuration: how far below z = 0 the face reaches
    /// (`sonotrode.amplitude_m` itself for a uniform face, or one that validation refuses).
    pub fn peak_of(config: &Config) -> f64 {
        Plate::of(config).map_or(config.sonotrode.amplitude_m, |p| p.peak_amplitude())
    }

    /// True when the plate does not move (A = 0): a static floor at z = 0.
    pub fn is_static(&self) -> bool {
        self.amplitude == 0.0
    }

    /// The stroke amplitude A, m.
    pub fn amplitude(&self) -> f64 {
        self.amplitude
    }

    /// Start time of ramp k: t_k = (k/2 − φ/2π) / f.
    #[inline]
    pub fn ramp_start(&self, k: i64) -> f64 {
        (k as f64 * 0.5 - self.phase_cycles) / self.frequency
    }

    /// The ramp containing t, defined so that `ramp_index(ramp_start(k)) == k` exactly:
    /// the unique k with t_k ≤ t < t_{k+1}, in the same arithmetic as [`Plate::ramp_start`].
    #[inline]
    pub fn ramp_index(&self, t: f64) -> i64 {
        let mut k = (2.0 * (self.frequency * t + self.phase_cycles)).floor() as i64;
        while self.ramp_start(k) > t {
            k -= 1;
        }
        while self.ramp_start(k + 1) <= t {
            k += 1;
        }
        k
    }

    /// Height s(t) and velocity s'(t) of the plate's centre at time t.
    pub fn motion(&self, t: f64) -> (f64, f64) {
        self.motion_at(0.0, 0.0, t)
    }

    /// Height s(x, y, t) and velocity ∂s/∂t of the face at (x, y) at time t: the waveform
    /// of amplitude A₀ P(x, y) (A₀ without a profile).
    pub fn motion_at(&self, x: f64, y: f64, t: f64) -> (f64, f64) {
        if self.is_static() {
            return (0.0, 0.0);
        }
        let a = match &self.profile {
            None => self.amplitude,
            Some(p) => self.amplitude * p.ratio(x, y),
        };
        match self.waveform {
            Waveform::Triangle => {
                let k = self.ramp_index(t);
                self.triangle_on_ramp(a, k, t)
            }
            Waveform::Sine => {
                let th = self.omega * t + self.phase_cycles * std::f64::consts::TAU;
                (-a * th.cos(), a * self.omega * th.sin())
            }
        }
    }

    /// The uniform plate's height and velocity on ramp k at t (the triangle wave; a part on
    /// the sonotrode moves so, and validation refuses one with the sine).
    #[inline]
    pub(crate) fn stroke_on_ramp(&self, k: i64, t: f64) -> (f64, f64) {
        self.triangle_on_ramp(self.amplitude, k, t)
    }

    /// Triangle wave of amplitude `a` on ramp k: s = s_k + v_k (t − t_k) with s_k = ∓a and
    /// v_k = ±4af.
    #[inline]
    fn triangle_on_ramp(&self, a: f64, k: i64, t: f64) -> (f64, f64) {
        let speed = 4.0 * a * self.frequency;
        let (s0, v) = if k.rem_euclid(2) == 0 { (-a, speed) } else { (a, -speed) };
        (s0 + v * (t - self.ramp_start(k)), v)
    }

    /// Whether a sphere on the vertical motion `p` may touch the plate by `t_until`: false
    /// only when [`Plate::next_contact`] from `t_from` is certainly later, so that a caller
    /// with an event at `t_until` can skip the ramp walk.
    ///
    /// Contact needs the centre in the band the moving plate sweeps, z ≤ σ/2 + A. Under
    /// gravity (g ≥ 0, as the configuration's validation requires) the height is concave
    /// (or linear) in time, so its lowest point on [t_from, t_until] is at one end: if both
    /// ends lie above the band, the sphere does not enter it in between. No root is solved (where finding the time of entry took a
    /// square root and a division, on the critical path of every prediction). The ends
    /// must clear the band by 10⁻⁹ σ/2, far above the rounding of a height, so that a
    /// contact computed at the band's edge is never skipped. A static plate has no band:
    /// always true.
    #[inline]
    pub fn may_touch_by(&self, p: &Vertical, half_sigma: f64, t_from: f64, t_until: f64) -> bool {
        if self.is_static() || !(t_until < f64::INFINITY) {
            return true;
        }
        let clear = half_sigma + self.band + 1e-9 * half_sigma;
        !(p.at(t_from).0 > clear && p.at(t_until).0 > clear)
    }

    /// The first time ≥ `t_from` at which a sphere of radius `half_sigma` on the vertical
    /// motion `p` touches the plate while approaching it; `f64::INFINITY` if never. With a
    /// profile, `path` gives the sphere's horizontal path from `p.t0` (called only then).
    pub fn next_contact(&self, p: &Vertical, path: impl Fn() -> Path, half_sigma: f64, t_from: f64) -> f64 {
        if self.is_static() {
            let (z, vz) = p.at(t_from);
            return t_from + first_entry(z - half_sigma, vz, -0.5 * p.g);
        }
        let top = half_sigma + self.band;
        let path = self.profile.as_ref().map(|_| path());
        let mut t = t_from;
        if !(t < self.horizon) {
            return f64::INFINITY;
        }
        let mut k = self.ramp_index(t);
        let mut walked = 0;
        for _ in 0..MAX_RAMPS {
            let (z, vz) = p.at(t);
            if z > top {
                // Above the band: fly straight to where the parabola re-enters it.
                let dt = first_entry(z - top, vz, -0.5 * p.g);
                if !dt.is_finite() {
                    return f64::INFINITY;
                }
                t += dt;
                if !(t < self.horizon) {
                    return f64::INFINITY;
                }
                k = self.ramp_index(t);
            }
            // Inside the band: walk ramps until contact or until the sphere leaves upward.
            // A validated plate has finite ramp starts up to the horizon; the bound on the
            // walk and the finiteness test keep an inconsistent one from looping forever.
            loop {
                let t_end = self.ramp_start(k + 1);
                walked += 1;
                if !(t_end < self.horizon) || walked > MAX_RAMPS {
                    return f64::INFINITY;
                }
                let t_lo = t.max(self.ramp_start(k));
                if let Some(hit) = self.contact_on_ramp(p, path.as_ref(), half_sigma, k, t_lo, t_end) {
                    return hit;
                }
                t = t_end;
                k += 1;
                if p.at(t).0 > top {
                    break;
                }
            }
        }
        f64::INFINITY
    }

    /// First contact on ramp k within [t_lo, t_end), if any.
    fn contact_on_ramp(
        &self,
        p: &Vertical,
        path: Option<&Path>,
        half_sigma: f64,
        k: i64,
        t_lo: f64,
        t_end: f64,
    ) -> Option<f64> {
        if let (Some(profile), Some(path)) = (&self.profile, path) {
            let (z, vz) = p.at(t_lo);
            let ramp = Ramp { a0: self.amplitude, z, vz, g: p.g, path, t0: p.t0, half_sigma, t_lo, t_end };
            return match self.waveform {
                Waveform::Sine => profile
                    .sine_contact_on_ramp(&ramp, (self.omega, self.phase_cycles * std::f64::consts::TAU)),
                // The unit saw-tooth on this ramp, from t_lo.
                Waveform::Triangle => profile.contact_on_ramp(&ramp, self.triangle_on_ramp(1.0, k, t_lo)),
            };
        }
        match self.waveform {
            Waveform::Triangle => {
                let (z, vz) = p.at(t_lo);
                let (s, vs) = self.triangle_on_ramp(self.amplitude, k, t_lo);
                let dt = first_entry(z - half_sigma - s, vz - vs, -0.5 * p.g);
                let hit = t_lo + dt;
                (hit < t_end).then_some(hit)
            }
            Waveform::Sine => self.sine_contact(p, half_sigma, t_lo, t_end),
        }
    }

    /// Guaranteed first root of the sine gap g(t) = z(t) − σ/2 + A cos θ on one ramp.
    fn sine_contact(&self, p: &Vertical, half_sigma: f64, t_lo: f64, t_end: f64) -> Option<f64> {
        let (a, w) = (self.amplitude, self.omega);
        let ph = self.phase_cycles * std::f64::consts::TAU;
        let gap = |t: f64| {
            let (z, _) = p.at(t);
            z - half_sigma + a * (w * t + ph).cos()
        };
        // g'(t) = vz(t) − Aω sin θ.
        let d1 = |t: f64| p.at(t).1 - a * w * (w * t + ph).sin();
        // g''(t) = −g − Aω² cos θ, monotone on a ramp.
        let d2 = |t: f64| -p.g - a * w * w * (w * t + ph).cos();
        let mut cuts = vec![t_lo];
        if let Some(r) = bisect_sign_change(&d2, t_lo, t_end) {
            cuts.push(r);
        }
        cuts.push(t_end);
        let mut pieces = vec![t_lo];
        for win in cuts.windows(2) {
            if let Some(r) = bisect_sign_change(&d1, win[0], win[1]) {
                pieces.push(r);
            }
            pieces.push(win[1]);
        }
        pieces.dedup();
        // The gap is monotone on each piece.
        for win in pieces.windows(2) {
            let (lo, hi) = (win[0], win[1]);
            let (g_lo, g_hi) = (gap(lo), gap(hi));
            let decreasing = g_hi < g_lo || (g_hi == g_lo && d1(lo) < 0.0);
            if !decreasing {
                continue;
            }
            if g_lo <= 0.0 {
                return (lo < t_end).then_some(lo);
            }
            if g_hi <= 0.0 {
                let r = bisect_first_nonpositive(&gap, lo, hi);
                return (r < t_end).then_some(r);
            }
        }
        None
    }
}

/// If the monotone function f changes sign strictly inside [lo, hi], its root.
fn bisect_sign_change(f: &impl Fn(f64) -> f64, lo: f64, hi: f64) -> Option<f64> {
    let (f_lo, f_hi) = (f(lo), f(hi));
    if f_lo == 0.0 || f_hi == 0.0 || (f_lo > 0.0) == (f_hi > 0.0) {
        return None;
    }
    let (mut lo, mut hi) = (lo, hi);
    let lo_positive = f_lo > 0.0;
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            return Some(hi);
        }
        if (f(mid) > 0.0) == lo_positive {
            lo = mid;
        } else {
            hi = mid;
        }
    }
}

/// For f decreasing on [lo, hi] with f(lo) > 0 ≥ f(hi): the first representable t with
/// f(t) ≤ 0.
fn bisect_first_nonpositive(f: &impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            return hi;
        }
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate(w: Waveform) -> Plate {
        Plate::new(&Sonotrode {
            amplitude_m: 25e-6,
            frequency_hz: 20e3,
            phase_rad: 0.3,
            waveform: w,
            profile: crate::config::Profile::Uniform,
        })
    }

    fn no_path() -> Path {
        unreachable!("a uniform plate asks for no path")
    }

    #[test]
    fn ramp_index_is_consistent_with_ramp_start() {
        let p = plate(Waveform::Triangle);
        for k in -5..200_000i64 {
            assert_eq!(p.ramp_index(p.ramp_start(k)), k);
        }
    }

    #[test]
    fn triangle_is_continuous_and_bounded() {
        let p = plate(Waveform::Triangle);
        for k in 0..1000 {
            let t = p.ramp_start(k);
            let (s, _) = p.motion(t);
            let expect = if k % 2 == 0 { -25e-6 } else { 25e-6 };
            assert!((s - expect).abs() < 1e-18);
        }
    }

    /// The ramp walk may be skipped only where it finds no contact by then: spheres rising,
    /// falling and turning over the band, for both waveforms, against the contact itself.
    #[test]
    fn skipped_walks_find_no_earlier_contact() {
        let (mut skipped, mut kept) = (0, 0);
        for w in [Waveform::Triangle, Waveform::Sine] {
            let p = plate(w);
            for k in 0..4000 {
                let x = k as f64 / 4000.0;
                let v = Vertical {
                    z: 0.0015 + 30e-6 * (3.0 * x).fract() * 3.0,
                    vz: (7.0 * x).fract() * 0.2 - 0.1,
                    t0: 1e-3 * x,
                    g: 9.81,
                };
                let t_contact = p.next_contact(&v, no_path, 0.0015, v.t0);
                for dt in [1e-6, 1e-5, 1e-4, 1e-3, 1e-2] {
                    let t_until = v.t0 + dt;
                    if p.may_touch_by(&v, 0.0015, v.t0, t_until) {
                        kept += 1;
                    } else {
                        skipped += 1;
                        assert!(
                            t_contact > t_until,
                            "{w:?}: contact at {t_contact} skipped before {t_until}"
                        );
                    }
                }
            }
        }
        assert!(skipped > 1000 && kept > 1000, "{skipped} skipped, {kept} kept");
    }

    #[test]
    fn falling_sphere_meets_both_waveforms_where_the_plate_is() {
        for w in [Waveform::Triangle, Waveform::Sine] {
            let p = plate(w);
            let v = Vertical { z: 0.01, vz: 0.0, t0: 0.0, g: 9.81 };
            let t = p.next_contact(&v, no_path, 0.0015, 0.0);
            assert!(t.is_finite());
            let (z, vz) = v.at(t);
            let (s, vs) = p.motion(t);
            assert!((z - 0.0015 - s).abs() < 1e-15, "{w:?}: gap {}", z - 0.0015 - s);
            assert!(vz - vs < 0.0, "approaching");
            // Lower bound: it cannot touch before reaching the top of the band.
            let t_top = ((0.01 - 0.0015 - 25e-6) * 2.0 / 9.81f64).sqrt();
            assert!(t >= t_top - 1e-15);
        }
    }
}
