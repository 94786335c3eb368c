//! AVX2 kernels of the per-step motion update (x86-64 only, chosen at run time).
//!
//! They compute exactly what the portable loops of [`crate::motion_split`] compute, four
//! contacts, grains or VPs per instruction instead of one or two: the same IEEE operations in
//! the same order, without fused multiply–adds, so the bits are the same on every machine
//! (`motion_split::tests::avx2_kernels_give_the_portable_bits`). Why hand-written intrinsics:
//! the compiler packs these loops only partly (its square roots stay scalar, and so does the
//! per-grain rotation series), and on the reference specimen the chord ends were nearly half of
//! the move. The VP areas gain from the interleaved vertex layout ([`crate::Mesh::vxy`]): a
//! vertex is one 16-byte load, so two VPs' three corners fill three 256-bit registers.
//!
//! Lanes are loaded with `_mm256_set_pd` (or `_mm_set_pd` of an `[x, y]` pair, which compiles
//! to one load) from indexed slices and stored back from lane arrays. Every access is
//! bounds-checked except the VP kernel's vertex reads and the chord kernel's grain reads and
//! vertex writes, whose indices are range-checked once per call, before the loop
//! ([`vp_areas`], [`pair_chords`]); the dispatch, which checks the CPU first, is the other
//! `unsafe`.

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
fn pairs(p: __m256d, q: __m256d) -> [__m128d; 4] {
    let (lo, hi) = (_mm256_unpacklo_pd(p, q), _mm256_unpackhi_pd(p, q));
    [
        half_of(lo, 0),
        half_of(hi, 0),
        half_of(lo, 1),
        half_of(hi, 1),
    ]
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

/// [`gather`] without bounds checks.
///
/// # Safety
/// Every index of `i` is below `a.len()`.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn gather_unchecked(a: &[f64], i: [usize; 4]) -> __m256d {
    // SAFETY: the caller's.
    unsafe {
        _mm256_set_pd(
            *a.get_unchecked(i[3]),
            *a.get_unchecked(i[2]),
            *a.get_unchecked(i[1]),
            *a.get_unchecked(i[0]),
        )
    }
}

/// The largest entry of each of the four columns of `rows` (zeros if empty): two rows per
/// `vpmaxud` (written out: the compiler's own vectorisation of the fold transposes the rows
/// first, at three times the instructions).
#[inline]
#[target_feature(enable = "avx2")]
fn column_max(rows: &[[u32; 4]]) -> [u32; 4] {
    let mut acc = _mm256_setzero_si256();
    let mut pairs = rows.chunks_exact(2);
    for c in &mut pairs {
        let [p, q] = [c[0], c[1]].map(|r| r.map(|x| x as i32));
        let v = _mm256_set_epi32(q[3], q[2], q[1], q[0], p[3], p[2], p[1], p[0]);
        acc = _mm256_max_epu32(acc, v);
    }
    let m = _mm_max_epu32(
        _mm256_castsi256_si128(acc),
        _mm256_extracti128_si256::<1>(acc),
    );
    let mut top = [
        _mm_extract_epi32::<0>(m),
        _mm_extract_epi32::<1>(m),
        _mm_extract_epi32::<2>(m),
        _mm_extract_epi32::<3>(m),
    ]
    .map(|x| x as u32);
    for r in pairs.remainder() {
        top = [0, 1, 2, 3].map(|k| top[k].max(r[k]));
    }
    top
}

/// Grain-pair chord ends, four contacts per step: `pair2` entries `[a, b, v0, v1]`, grain
/// arrays `g = (x, y, r)`, vertex positions `vxy`. Returns how many leading entries (a
/// multiple of 4) it handled and whether a chord vanished. A block with a vanished chord is
/// redone contact by contact with [`crate::contact::pair_chord_vec`]. Handles none if an index
/// is out of range (the caller's checked loop then reports it).
///
/// Its grain reads and vertex writes are unchecked, after one pass for the largest indices
/// (as in [`vp_areas`]): sixteen bounds checks per four contacts.
#[allow(unsafe_code)]
#[target_feature(enable = "avx2")]
pub(crate) fn pair_chords(
    pair2: &[[u32; 4]],
    g: (&[f64], &[f64], &[f64]),
    vxy: &mut [[f64; 2]],
) -> (usize, bool) {
    let mut lost = false;
    let (gx, gy, gr) = g;
    let (gy, gr) = (&gy[..gx.len()], &gr[..gx.len()]);
    let top = column_max(pair2);
    if !pair2.is_empty()
        && (top[0].max(top[1]) as usize >= gx.len() || top[2].max(top[3]) as usize >= vxy.len())
    {
        return (0, false);
    }
    let one = _mm256_set1_pd(1.0);
    let half = _mm256_set1_pd(0.5);
    let zero = _mm256_setzero_pd();
    let mut blocks = pair2.chunks_exact(4);
    let mut pending: Option<Pending<'_>> = None;
    for ch in &mut blocks {
        let ia = [0, 1, 2, 3].map(|l| ch[l][0] as usize);
        let ib = [0, 1, 2, 3].map(|l| ch[l][1] as usize);
        // SAFETY: grain indices are at most `top[0]` or `top[1]`, below the arrays' length.
        let (xi, yi, ri, xj, yj, rj) = unsafe {
            (
                gather_unchecked(gx, ia),
                gather_unchecked(gy, ia),
                gather_unchecked(gr, ia),
                gather_unchecked(gx, ib),
                gather_unchecked(gy, ib),
                gather_unchecked(gr, ib),
            )
        };
        // `contact::pair_chord_vec`, operation for operation.
        let dx = _mm256_sub_pd(xj, xi);
        let dy = _mm256_sub_pd(yj, yi);
        let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
        let inv = _mm256_div_pd(one, d2);
        let ri2 = _mm256_mul_pd(ri, ri);
        let kp = _mm256_mul_pd(
            _mm256_sub_pd(_mm256_add_pd(d2, ri2), _mm256_mul_pd(rj, rj)),
            half,
        );
        let q2 = _mm256_sub_pd(_mm256_mul_pd(ri2, d2), _mm256_mul_pd(kp, kp));
        let k = _mm256_mul_pd(kp, inv);
        // Ordered "greater than": false for NaN, as `pair_chord_vec`'s `<= 0` tests return
        // before using it.
        let ok = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(d2, zero),
            _mm256_cmp_pd::<_CMP_GT_OQ>(q2, zero),
        );
        if _mm256_movemask_pd(ok) != 0b1111 {
            if let Some(p) = pending.take() {
                // SAFETY: vertex indices are at most `top[2]` or `top[3]`, below `vxy.len()`.
                unsafe { chord_store(p, vxy) };
            }
            lost |= fallback(ch, (gx, gy, gr), vxy);
            continue;
        }
        let q = _mm256_mul_pd(_mm256_sqrt_pd(q2), inv);
        let fx = _mm256_add_pd(xi, _mm256_mul_pd(k, dx));
        let fy = _mm256_add_pd(yi, _mm256_mul_pd(k, dy));
        // Software-pipelined: the previous block's ends are stored now, so their operations,
        // whose square root has long finished, do not wait in the scheduler behind this one's.
        if let Some(p) = pending.replace((ch, q, fx, fy, dx, dy)) {
            // SAFETY: as in the fallback branch.
            unsafe { chord_store(p, vxy) };
        }
    }
    if let Some(p) = pending {
        // SAFETY: as in the fallback branch.
        unsafe { chord_store(p, vxy) };
    }
    (pair2.len() - blocks.remainder().len(), lost)
}

/// A block of [`pair_chords`] whose ends are not stored yet: its rows, `q`, the feet `fx`, `fy`
/// and the centre offsets `dx`, `dy`.
type Pending<'a> = (&'a [[u32; 4]], __m256d, __m256d, __m256d, __m256d, __m256d);

/// Stores a [`Pending`] block's chord ends.
///
/// # Safety
/// Every vertex index of its rows is below `vxy.len()`.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn chord_store((ch, q, fx, fy, dx, dy): Pending<'_>, vxy: &mut [[f64; 2]]) {
    let hx = _mm256_mul_pd(q, dx);
    let hy = _mm256_mul_pd(q, dy);
    let e0 = pairs(_mm256_add_pd(fx, hy), _mm256_sub_pd(fy, hx));
    let e1 = pairs(_mm256_sub_pd(fx, hy), _mm256_add_pd(fy, hx));
    for l in 0..4 {
        let (p, q) = (ch[l][2] as usize, ch[l][3] as usize);
        // SAFETY: the caller's.
        unsafe {
            *vxy.get_unchecked_mut(p) = lanes2(e0[l]);
            *vxy.get_unchecked_mut(q) = lanes2(e1[l]);
        }
    }
}

/// A block with a vanished chord, contact by contact (out of line, so the kernel does not keep
/// its scalar loads alive for it).
#[cold]
#[inline(never)]
fn fallback(ch: &[[u32; 4]], g: (&[f64], &[f64], &[f64]), vxy: &mut [[f64; 2]]) -> bool {
    let mut lost = false;
    for &c in ch {
        lost |= crate::motion_split::pair_ends(g, vxy, c);
    }
    lost
}

/// Arc vertices and centres, four grains per step: grain `grain[i]`'s vertices are entries
/// `start[i]..start[i + 1]` of `v` (vertex) and `u = (ux, uy)` (build-time unit offsets), its
/// centre vertex `centre[i]` ([`crate::mesh::NONE`] if none);
/// `g = (x, y, r, θ)` the grains, `th0` their build orientations. Each grain's rotation is
/// `motion_split::small_sin_cos` of `θ − θ₀` in four lanes. Returns how many leading grains (a
/// multiple of 4) it handled; a block with a rotation beyond the series' range is left to the
/// caller's scalar loop, which then also handles every grain after it.
#[allow(clippy::type_complexity)]
#[target_feature(enable = "avx2")]
pub(crate) fn arcs(
    (grain, start, v, centre): (&[u32], &[u32], &[u32], &[u32]),
    (ux, uy): (&[f64], &[f64]),
    (gx, gy, gr, gt): (&[f64], &[f64], &[f64], &[f64]),
    th0: &[f64],
    vxy: &mut [[f64; 2]],
) -> usize {
    use crate::motion_split::{COS_TAYLOR, SIN_TAYLOR, SMALL_ANGLE};
    let n = gx.len();
    let (gy, gr, gt, th0) = (&gy[..n], &gr[..n], &gt[..n], &th0[..n]);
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
        let (cxy, axy, bxy) = (pairs(x0, y0), pairs(rc, rs), pairs(nrs, rc));
        for l in 0..4 {
            let i = 4 * b + l;
            if centre[i] != crate::mesh::NONE {
                vxy[centre[i] as usize] = lanes2(cxy[l]);
            }
            let (lo, hi) = (start[i] as usize, start[i + 1] as usize);
            for ((&vi, &u0), &u1) in v[lo..hi].iter().zip(&ux[lo..hi]).zip(&uy[lo..hi]) {
                let p = _mm_add_pd(
                    _mm_add_pd(cxy[l], _mm_mul_pd(axy[l], _mm_set1_pd(u0))),
                    _mm_mul_pd(bxy[l], _mm_set1_pd(u1)),
                );
                vxy[vi as usize] = lanes2(p);
            }
        }
        done += 4;
    }
    done
}

/// `[x_i, y_i, x_j, y_j]` of vertices `i`, `j`.
///
/// # Safety
/// `i` and `j` are below `v.len()`.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn two(v: &[[f64; 2]], i: u32, j: u32) -> __m256d {
    // SAFETY: the caller's.
    let (p, q) = unsafe { (*v.get_unchecked(i as usize), *v.get_unchecked(j as usize)) };
    _mm256_set_m128d(_mm_set_pd(q[1], q[0]), _mm_set_pd(p[1], p[0]))
}

/// The two products of [`crate::mesh::tri_area`]'s cross product for triangles `p` (lanes 0, 1)
/// and `q` (lanes 2, 3): `[(x_b − x_0)(y_c − y_0), (y_b − y_0)(x_c − x_0)]` each.
///
/// # Safety
/// Every index of `p` and `q` is below `v.len()`.
#[allow(unsafe_code)]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn cross(v: &[[f64; 2]], p: [u32; 3], q: [u32; 3]) -> __m256d {
    // SAFETY: the caller's.
    let (a, b, c) = unsafe { (two(v, p[0], q[0]), two(v, p[1], q[1]), two(v, p[2], q[2])) };
    let d1 = _mm256_sub_pd(b, a);
    let d2 = _mm256_sub_pd(c, a);
    _mm256_mul_pd(d1, _mm256_permute_pd::<0b0101>(d2))
}

/// VP areas, four VPs per step: `tri` the triangles, `vxy` the vertices; writes each VP's area
/// `a`, volume `V = a·t` and `dV/dt = (V − V_old)·inv_dt` (`vol` holds `V_old` on entry), with
/// [`crate::mesh::tri_area`]'s operations (the cross product's difference by `hsub`, which
/// subtracts lane 1 from lane 0 as `tri_area` does). Returns how many leading VPs (a multiple
/// of 4) it handled: none if a vertex index is out of range, which the caller's bounds-checked
/// loop then reports.
///
/// The vertex reads are unchecked, after one pass that finds the largest index: twelve bounds
/// checks per four VPs were a sixth of this loop's instructions (−1.1 µs of ≈ 6.7 on the
/// reference specimen), the pass costs ≈ 0.2 µs.
#[allow(unsafe_code)]
#[target_feature(enable = "avx2")]
pub(crate) fn vp_areas(
    tri: &[[u32; 3]],
    v: &[[f64; 2]],
    (dvdt, vol, area): (&mut [f64], &mut [f64], &mut [f64]),
    (t, inv_dt): (f64, f64),
) -> usize {
    let n = tri.len();
    let (dvdt, vol, area) = (&mut dvdt[..n], &mut vol[..n], &mut area[..n]);
    // A max reduction, which the compiler vectorises (an early-exit `any` it does not).
    let top = tri.as_flattened().iter().fold(0, |m, &i| m.max(i));
    if !tri.is_empty() && top as usize >= v.len() {
        return 0;
    }
    let half = _mm256_set1_pd(0.5);
    let tt = _mm256_set1_pd(t);
    let idt = _mm256_set1_pd(inv_dt);
    let m = n / 4 * 4;
    for (((t4, d4), v4), a4) in tri[..m]
        .chunks_exact(4)
        .zip(dvdt[..m].chunks_exact_mut(4))
        .zip(vol[..m].chunks_exact_mut(4))
        .zip(area[..m].chunks_exact_mut(4))
    {
        // SAFETY: every index is at most `top`, below `v.len()`.
        let (c01, c23) = unsafe { (cross(v, t4[0], t4[1]), cross(v, t4[2], t4[3])) };
        let h = _mm256_hsub_pd(c01, c23);
        let ar = _mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_mul_pd(half, h));
        let vn = _mm256_mul_pd(ar, tt);
        let old = _mm256_set_pd(v4[3], v4[2], v4[1], v4[0]);
        let dv = _mm256_mul_pd(_mm256_sub_pd(vn, old), idt);
        d4.copy_from_slice(&lanes(dv));
        v4.copy_from_slice(&lanes(vn));
        a4.copy_from_slice(&lanes(ar));
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`vp_areas`] gives `tri_area`'s bits on valid triangles, and touches nothing (returning
    /// 0, so the caller's checked loop reports the index) when one index is out of range: its
    /// reads are unchecked, so the range check is what keeps them in bounds.
    #[test]
    #[allow(unsafe_code)]
    fn vp_areas_checks_the_indices_first() {
        if !available() {
            return;
        }
        let v: Vec<[f64; 2]> = (0..9)
            .map(|i| [0.1 * (i as f64).sin() + i as f64, 0.3 * (i * i) as f64])
            .collect();
        let mut tri = vec![[0, 1, 2], [2, 3, 4], [5, 6, 7], [8, 0, 4], [1, 5, 8]];
        let run = |tri: &[[u32; 3]]| {
            let (mut d, mut vol, mut a) = (vec![7.0; 5], vec![1.0; 5], vec![7.0; 5]);
            // SAFETY: the test returned above unless this CPU has AVX2.
            let n = unsafe { vp_areas(tri, &v, (&mut d, &mut vol, &mut a), (2.0, 0.5)) };
            (n, d, vol, a)
        };
        let (n, d, vol, a) = run(&tri);
        assert_eq!(n, 4);
        for i in 0..4 {
            let ar = crate::mesh::tri_area(&v, tri[i]);
            assert_eq!(a[i].to_bits(), ar.to_bits());
            assert_eq!(vol[i].to_bits(), (ar * 2.0).to_bits());
            assert_eq!(d[i].to_bits(), ((ar * 2.0 - 1.0) * 0.5).to_bits());
        }
        assert_eq!(
            (d[4], vol[4], a[4]),
            (7.0, 1.0, 7.0),
            "the fifth VP is the caller's"
        );
        tri[2][1] = 9;
        assert_eq!(run(&tri), (0, vec![7.0; 5], vec![1.0; 5], vec![7.0; 5]));
    }

    /// [`column_max`] is the per-column maximum (odd and even row counts, empty), and
    /// [`pair_chords`] writes nothing when a grain or vertex index is out of range.
    #[test]
    #[allow(unsafe_code)]
    fn pair_chords_checks_the_indices_first() {
        if !available() {
            return;
        }
        let rows: Vec<[u32; 4]> = (0..9u32)
            .map(|i| [i * 7 % 5, (i * 3 + 1) % 8, 100 - i, i * i])
            .collect();
        for n in [0, 1, 2, 8, 9] {
            let want = rows[..n].iter().fold([0; 4], |m: [u32; 4], r| {
                [0, 1, 2, 3].map(|k| m[k].max(r[k]))
            });
            // SAFETY: the test returned above unless this CPU has AVX2.
            assert_eq!(unsafe { column_max(&rows[..n]) }, want, "{n} rows");
        }
        // Four pairs of unit discs 1.5 apart on a line: every chord exists.
        let gx: Vec<f64> = (0..8).map(|i| 1.5 * i as f64).collect();
        let (gy, gr) = (vec![0.0; 8], vec![1.0; 8]);
        let mut pair2: Vec<[u32; 4]> = (0..4)
            .map(|k| [2 * k, 2 * k + 1, 2 * k, 2 * k + 1])
            .collect();
        let run = |pair2: &[[u32; 4]]| {
            let mut v = vec![[9.0, 9.0]; 8];
            // SAFETY: as above.
            let r = unsafe { pair_chords(pair2, (&gx, &gy, &gr), &mut v) };
            (r, v)
        };
        let (r, v) = run(&pair2);
        assert_eq!(r, (4, false));
        // The chord of two unit circles 1.5 apart: x = 0.75 from the first, half-length √0.4375.
        let h = 0.4375f64.sqrt();
        for k in 0..4 {
            let x = 1.5 * (2 * k) as f64 + 0.75;
            let (e0, e1) = (v[2 * k], v[2 * k + 1]);
            assert!(
                (e0[0] - x).abs() < 1e-14 && (e0[1] + h).abs() < 1e-14,
                "{e0:?}"
            );
            assert!(
                (e1[0] - x).abs() < 1e-14 && (e1[1] - h).abs() < 1e-14,
                "{e1:?}"
            );
        }
        pair2[3][1] = 8;
        assert_eq!(
            run(&pair2),
            ((0, false), vec![[9.0, 9.0]; 8]),
            "grain index 8 of 8"
        );
        pair2[3][1] = 7;
        pair2[2][3] = 8;
        assert_eq!(
            run(&pair2),
            ((0, false), vec![[9.0, 9.0]; 8]),
            "vertex index 8 of 8"
        );
    }
}
