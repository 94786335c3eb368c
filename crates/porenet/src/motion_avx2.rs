//! AVX2 kernels of the per-step motion update (x86-64 only, chosen at run time).
//!
//! They compute exactly what the portable loops of [`crate::motion_split`] compute, four
//! contacts or grains per instruction instead of one or two: the same IEEE operations in the
//! same order, without fused multiply–adds, so the bits are the same on every machine
//! (`motion_split::tests::avx2_kernels_give_the_portable_bits`). Why hand-written intrinsics:
//! the compiler packs these loops only partly (its square roots stay scalar, and so does the
//! per-grain rotation series), and on the reference specimen the chord ends were nearly half of
//! the move. The VP area loop was tried too and was not faster: its cost is the six gathered
//! coordinates per VP, which four lanes do not reduce.
//!
//! Lanes are loaded with `_mm256_set_pd` from indexed slices and stored back lane by lane, so
//! every access stays bounds-checked and the kernels need no `unsafe` themselves; only the
//! dispatch, which checks the CPU first, does.

use core::arch::x86_64::*;

/// Whether this CPU runs the kernels (cached by the standard library after the first call).
#[inline]
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

#[inline]
#[target_feature(enable = "avx2")]
fn lanes(v: __m256d) -> [f64; 4] {
    let lo = _mm256_castpd256_pd128(v);
    let hi = _mm256_extractf128_pd::<1>(v);
    [
        _mm_cvtsd_f64(lo),
        _mm_cvtsd_f64(_mm_unpackhi_pd(lo, lo)),
        _mm_cvtsd_f64(hi),
        _mm_cvtsd_f64(_mm_unpackhi_pd(hi, hi)),
    ]
}

#[inline]
#[target_feature(enable = "avx2")]
fn half_of(v: __m256d, hi: usize) -> __m128d {
    if hi == 0 {
        _mm256_castpd256_pd128(v)
    } else {
        _mm256_extractf128_pd::<1>(v)
    }
}

#[inline]
#[target_feature(enable = "avx2")]
fn lanes2(v: __m128d) -> [f64; 2] {
    [_mm_cvtsd_f64(v), _mm_cvtsd_f64(_mm_unpackhi_pd(v, v))]
}

#[inline]
#[target_feature(enable = "avx2")]
fn gather(a: &[f64], i: [usize; 4]) -> __m256d {
    _mm256_set_pd(a[i[3]], a[i[2]], a[i[1]], a[i[0]])
}

/// Grain-pair chord ends, four contacts per step: `pair2` entries `[a, b, v0, v1]`, grain
/// arrays `g = (x, y, r)`, vertex arrays `vx`, `vy`. Returns how many leading entries (a
/// multiple of 4) it handled and whether a chord vanished. A block with a vanished chord is
/// redone contact by contact with [`crate::contact::pair_chord_vec`].
#[target_feature(enable = "avx2")]
pub(crate) fn pair_chords(
    pair2: &[[u32; 4]],
    g: (&[f64], &[f64], &[f64]),
    vx: &mut [f64],
    vy: &mut [f64],
) -> (usize, bool) {
    let mut lost = false;
    // Equal lengths let one bounds check per index cover all three grain arrays (and both
    // vertex arrays).
    let (gx, gy, gr) = g;
    let (gy, gr) = (&gy[..gx.len()], &gr[..gx.len()]);
    let vy = &mut vy[..vx.len()];
    let one = _mm256_set1_pd(1.0);
    let half = _mm256_set1_pd(0.5);
    let zero = _mm256_setzero_pd();
    let mut blocks = pair2.chunks_exact(4);
    for ch in &mut blocks {
        let ia = [0, 1, 2, 3].map(|l| ch[l][0] as usize);
        let ib = [0, 1, 2, 3].map(|l| ch[l][1] as usize);
        let (xi, yi, ri) = (gather(gx, ia), gather(gy, ia), gather(gr, ia));
        let (xj, yj, rj) = (gather(gx, ib), gather(gy, ib), gather(gr, ib));
        // `contact::pair_chord_vec`, operation for operation.
        let dx = _mm256_sub_pd(xj, xi);
        let dy = _mm256_sub_pd(yj, yi);
        let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
        let inv = _mm256_div_pd(one, d2);
        let ri2 = _mm256_mul_pd(ri, ri);
        let k = _mm256_mul_pd(
            _mm256_sub_pd(_mm256_add_pd(d2, ri2), _mm256_mul_pd(rj, rj)),
            _mm256_mul_pd(half, inv),
        );
        let q2 = _mm256_sub_pd(_mm256_mul_pd(ri2, inv), _mm256_mul_pd(k, k));
        // Ordered "greater than": false for NaN, as `pair_chord_vec`'s `<= 0` tests return
        // before using it.
        let ok = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(d2, zero),
            _mm256_cmp_pd::<_CMP_GT_OQ>(q2, zero),
        );
        if _mm256_movemask_pd(ok) != 0b1111 {
            lost |= fallback(ch, (gx, gy, gr), vx, vy);
            continue;
        }
        let q = _mm256_sqrt_pd(q2);
        let fx = _mm256_add_pd(xi, _mm256_mul_pd(k, dx));
        let fy = _mm256_add_pd(yi, _mm256_mul_pd(k, dy));
        let hx = _mm256_mul_pd(q, dx);
        let hy = _mm256_mul_pd(q, dy);
        let e0x = lanes(_mm256_add_pd(fx, hy));
        let e0y = lanes(_mm256_sub_pd(fy, hx));
        let e1x = lanes(_mm256_sub_pd(fx, hy));
        let e1y = lanes(_mm256_add_pd(fy, hx));
        for l in 0..4 {
            let (p, q) = (ch[l][2] as usize, ch[l][3] as usize);
            vx[p] = e0x[l];
            vy[p] = e0y[l];
            vx[q] = e1x[l];
            vy[q] = e1y[l];
        }
    }
    (pair2.len() - blocks.remainder().len(), lost)
}

/// A block with a vanished chord, contact by contact (out of line, so the kernel does not keep
/// its scalar loads alive for it).
#[cold]
#[inline(never)]
fn fallback(ch: &[[u32; 4]], g: (&[f64], &[f64], &[f64]), vx: &mut [f64], vy: &mut [f64]) -> bool {
    let mut lost = false;
    for &c in ch {
        lost |= crate::motion_split::pair_ends(g, vx, vy, c);
    }
    lost
}

/// Arc vertices, four grains per step: grain `grain[i]`'s vertices are entries
/// `start[i]..start[i + 1]` of `v` (vertex) and `u = (ux, uy)` (build-time unit offsets);
/// `g = (x, y, r, θ)` the grains, `th0` their build orientations. Each grain's rotation is
/// `motion_split::small_sin_cos` of `θ − θ₀` in four lanes. Returns how many leading grains (a
/// multiple of 4) it handled; a block with a rotation beyond the series' range is left to the
/// caller's scalar loop, which then also handles every grain after it.
#[allow(clippy::type_complexity)]
#[target_feature(enable = "avx2")]
pub(crate) fn arcs(
    (grain, start, v): (&[u32], &[u32], &[u32]),
    (ux, uy): (&[f64], &[f64]),
    (gx, gy, gr, gt): (&[f64], &[f64], &[f64], &[f64]),
    th0: &[f64],
    vx: &mut [f64],
    vy: &mut [f64],
) -> usize {
    use crate::motion_split::{COS_TAYLOR, SIN_TAYLOR, SMALL_ANGLE};
    let n = gx.len();
    let (gy, gr, gt, th0) = (&gy[..n], &gr[..n], &gt[..n], &th0[..n]);
    let vy = &mut vy[..vx.len()];
    let (ux, uy) = (&ux[..v.len()], &uy[..v.len()]);
    let s = SIN_TAYLOR.map(|x| _mm256_set1_pd(x));
    let c = COS_TAYLOR.map(|x| _mm256_set1_pd(x));
    let one = _mm256_set1_pd(1.0);
    let limit = _mm256_set1_pd(SMALL_ANGLE);
    let sign = _mm256_set1_pd(-0.0);
    let mut done = 0;
    for (b, g4) in grain.chunks_exact(4).enumerate() {
        let gi = [0, 1, 2, 3].map(|l| g4[l] as usize);
        let x = _mm256_sub_pd(gather(gt, gi), gather(th0, gi));
        // |x| < limit in every lane (`andnot` clears the sign bit).
        let small = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(sign, x), limit);
        if _mm256_movemask_pd(small) != 0b1111 {
            break;
        }
        let x2 = _mm256_mul_pd(x, x);
        let mul = _mm256_mul_pd;
        let add = _mm256_add_pd;
        // `small_sin_cos`'s Horner forms, operation for operation.
        let ps = add(s[0], mul(x2, add(s[1], mul(x2, add(s[2], mul(x2, s[3]))))));
        let sn = add(x, mul(mul(x, x2), ps));
        let pc = add(
            c[0],
            mul(
                x2,
                add(c[1], mul(x2, add(c[2], mul(x2, add(c[3], mul(x2, c[4])))))),
            ),
        );
        let cs = add(one, mul(x2, pc));
        let r = gather(gr, gi);
        let (rc, rs) = (mul(r, cs), mul(r, sn));
        let (x0, y0) = (gather(gx, gi), gather(gy, gi));
        // Per grain `[x0, y0]`, `[r·cos, r·sin]` and `[−r·sin, r·cos]`, so each vertex's x and
        // y come from one packed `c + a·u0 + b·u1`: `x0 + rc·u0 + (−rs)·u1` has the bits of
        // `x0 + rc·u0 − rs·u1` (negation and `p + (−q) = p − q` are exact).
        let nrs = _mm256_sub_pd(_mm256_setzero_pd(), rs);
        let pairs = |p: __m256d, q: __m256d| {
            let (lo, hi) = (_mm256_unpacklo_pd(p, q), _mm256_unpackhi_pd(p, q));
            [
                half_of(lo, 0),
                half_of(hi, 0),
                half_of(lo, 1),
                half_of(hi, 1),
            ]
        };
        let (cxy, axy, bxy) = (pairs(x0, y0), pairs(rc, rs), pairs(nrs, rc));
        for l in 0..4 {
            let i = 4 * b + l;
            let (lo, hi) = (start[i] as usize, start[i + 1] as usize);
            for ((&vi, &u0), &u1) in v[lo..hi].iter().zip(&ux[lo..hi]).zip(&uy[lo..hi]) {
                let p = _mm_add_pd(
                    _mm_add_pd(cxy[l], _mm_mul_pd(axy[l], _mm_set1_pd(u0))),
                    _mm_mul_pd(bxy[l], _mm_set1_pd(u1)),
                );
                let [x, y] = lanes2(p);
                vx[vi as usize] = x;
                vy[vi as usize] = y;
            }
        }
        done += 4;
    }
    done
}
