//! Checkpoint and restore (issue 6): a run checkpointed, dropped, read back and continued ends
//! bit-for-bit where the uninterrupted run ends, in the confinement stage, across the switch to
//! injection, and across remeshes; bad checkpoint files give errors naming the file.
//!
//! Every comparison here is exact (`f64::to_bits`, or the checkpoint bytes of the whole state):
//! the same operations in the same order give the same bits, so any difference at all means
//! some state was lost or rebuilt differently.

use std::path::Path;

use hf::checkpoint::{decode_checkpoint, encode_checkpoint, CHECKPOINT_VERSION};
use hf::{read_checkpoint, write_checkpoint, HfError, Scene, Simulation, StageKind, Stop};

/// The small coupled scene of tests/coupled.rs: 10 × 10 mm (124 grains), confined to 20 MPa,
/// 90 MPa injection into 15 MPa water, DEM step 1e-8 s.
fn scene(scheme: &str) -> Scene {
    let text = format!(
        r#"
[specimen]
width = 0.010
height = 0.010
seed = 1

[walls]
p1 = 20e6
p2 = 20e6

[injection]
pressure = 90e6
temperature = 277.15
slot_width = 5e-4

[initial]
pore_pressure = 15e6

[time]
flow_scheme = "{scheme}"

# Remesh every 0.2 % of d_min of motion (default 5 %): the coupled run is stable, so grains move
# little; this makes the resumed legs cross remeshes.
[network]
remesh_motion = 0.002

[run]
dt = 1e-8
"#
    );
    Scene::from_toml(&text, "checkpoint.toml", Path::new(".")).unwrap()
}

/// The state a test compares, as bits: grains, bonds, walls, VPs, mass balance, counters.
#[derive(Debug, PartialEq)]
struct Fingerprint {
    steps: u64,
    time: u64,
    stage: Option<StageKind>,
    grains: Vec<[u64; 6]>,
    bonds: Vec<(usize, usize, bool, Option<u64>)>,
    walls: Vec<[u64; 2]>,
    remeshes: u64,
    vp: Vec<[u64; 3]>,
    mass: Option<[u64; 5]>,
}

fn fingerprint(sim: &Simulation) -> Fingerprint {
    let p = sim.world().particles();
    let grains = (0..p.len())
        .map(|i| {
            [
                p.x()[i],
                p.y()[i],
                p.theta()[i],
                p.vx()[i],
                p.vy()[i],
                p.omega()[i],
            ]
            .map(f64::to_bits)
        })
        .collect();
    let bonds = sim
        .world()
        .bonds()
        .iter()
        .map(|b| (b.i, b.j, b.broken, b.break_time.map(f64::to_bits)))
        .collect();
    let walls = sim
        .world()
        .walls()
        .iter()
        .map(|w| [w.position().to_bits(), w.force().to_bits()])
        .collect();
    let c = sim.coupled();
    let vp = c
        .map(|c| {
            let s = c.flow_state();
            (0..s.pressure.len())
                .map(|i| [s.pressure[i], s.m_q[i], s.m_p[i]].map(f64::to_bits))
                .collect()
        })
        .unwrap_or_default();
    let mass = c.map(|c| {
        let m = c.mass_balance();
        [
            m.liquid_kg,
            m.gas_kg,
            m.initial_kg,
            m.injected_kg,
            m.rel_error,
        ]
        .map(f64::to_bits)
    });
    Fingerprint {
        steps: sim.steps(),
        time: sim.time().to_bits(),
        stage: sim.current_stage(),
        grains,
        bonds,
        walls,
        remeshes: c.map(|c| c.remeshes()).unwrap_or(0),
        vp,
        mass,
    }
}

fn run_to(sim: &mut Simulation, step: u64) {
    let n = step - sim.steps();
    sim.run_until(Stop::Steps(n)).unwrap();
    assert_eq!(sim.steps(), step, "the run stopped early");
}

/// Writes `sim` to a checkpoint file, drops it and reads it back.
fn round_trip(sim: Simulation, dir: &Path) -> Simulation {
    let path = dir.join("run.ckpt");
    write_checkpoint(&sim, &path).unwrap();
    assert!(
        !hf::output::tmp_path(&path).exists(),
        "the temporary file is renamed into place"
    );
    drop(sim);
    read_checkpoint(&path).unwrap()
}

/// A copy of `sim` through the in-memory encoding (so both runs share the preparation record,
/// whose wall time differs between two preparations, and the whole-state bytes can be compared).
fn twin(sim: &Simulation) -> Simulation {
    let p = Path::new("twin");
    decode_checkpoint(&encode_checkpoint(sim, p).unwrap(), p).unwrap()
}

/// Compares two runs: the fingerprint, then every byte of the whole state.
fn assert_identical(a: &Simulation, b: &Simulation) {
    assert_eq!(fingerprint(a), fingerprint(b));
    let p = Path::new("cmp");
    assert!(
        encode_checkpoint(a, p).unwrap() == encode_checkpoint(b, p).unwrap(),
        "fingerprints agree but some other state differs"
    );
}

/// Steps until the Inject stage has started (confinement done); returns that step.
fn confine(sim: &mut Simulation) -> u64 {
    while sim.current_stage() == Some(StageKind::Confine) {
        sim.step().unwrap();
    }
    assert_eq!(sim.current_stage(), Some(StageKind::Inject));
    sim.steps()
}

/// Explicit flow: checkpoints during confinement, shortly before the switch to injection, and
/// twice during injection, with remeshes in between; each restored run continues
/// bit-for-bit.
#[test]
fn explicit_run_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = Simulation::from_scene(&scene("explicit")).unwrap();
    let mut b = twin(&a);
    // Run A uninterrupted: confinement (11 300 steps), then 4 000 coupled steps, remeshing
    // often (network.remesh_motion = 0.002).
    let start = confine(&mut a);
    let end = start + 4_000;
    run_to(&mut a, end);

    // Run B: checkpoint mid-confinement, 50 steps before injection starts, and twice during
    // injection; drop and read back each time. Both injection legs cross remeshes.
    let mut remeshes_at_restore = Vec::new();
    for at in [start / 2, start - 50, start + 150, start + 450] {
        run_to(&mut b, at);
        let before = fingerprint(&b);
        b = round_trip(b, dir.path());
        assert_eq!(
            fingerprint(&b),
            before,
            "restore gives back the checkpointed state"
        );
        remeshes_at_restore.push(b.coupled().map(|c| c.remeshes()));
    }
    assert_eq!(remeshes_at_restore[1], None, "still confining");
    // The last leg on another thread count than run A's: results do not depend on it.
    let threads = if rayon::current_num_threads() > 1 {
        1
    } else {
        3
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| run_to(&mut b, end));
    let r_end = b.coupled().unwrap().remeshes();
    // Both resumed injection legs cross remeshes.
    assert!(
        remeshes_at_restore[3] > remeshes_at_restore[2],
        "{remeshes_at_restore:?}"
    );
    assert!(
        Some(r_end) > remeshes_at_restore[3],
        "{remeshes_at_restore:?} then {r_end}"
    );
    assert_identical(&a, &b);
    assert_eq!(
        a.summary().mass_balance_rel_error,
        b.summary().mass_balance_rel_error
    );
}

/// Implicit flow: the solver is not stored (PCG keeps only buffers between steps), and a
/// fresh one continues bit-for-bit, before and after the first remeshes.
#[test]
fn implicit_run_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = Simulation::from_scene(&scene("implicit")).unwrap();
    let start = confine(&mut a);
    let mut b = twin(&a);
    let end = start + 4_000;
    run_to(&mut a, end);
    let mut remeshes_at_restore = Vec::new();
    for at in [start + 150, start + 450] {
        run_to(&mut b, at);
        b = round_trip(b, dir.path());
        remeshes_at_restore.push(b.coupled().unwrap().remeshes());
    }
    run_to(&mut b, end);
    let r_end = b.coupled().unwrap().remeshes();
    assert!(
        remeshes_at_restore[1] > remeshes_at_restore[0],
        "{remeshes_at_restore:?}"
    );
    assert!(
        r_end > remeshes_at_restore[1],
        "{remeshes_at_restore:?} then {r_end}"
    );
    assert_identical(&a, &b);
}

/// A calibration test (uniaxial loading) checkpointed mid-load: the stress–strain record and
/// the platen state come back, and the run ends as the uninterrupted one.
#[test]
fn calibration_run_resumes_bit_for_bit() {
    let text = "[specimen]\nwidth = 0.012\nheight = 0.012\nseed = 2\n\
                [walls]\nleft = \"free\"\nright = \"free\"\ntop = \"moving\"\nbottom = \"moving\"\n\
                [loading]\nkind = \"uniaxial\"\nstrain_rate = 4.0\nsample_every = 50\n";
    let s = Scene::from_toml(text, "uniaxial.toml", Path::new(".")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut a = Simulation::from_scene(&s).unwrap();
    let mut b = twin(&a);
    run_to(&mut a, 20_000);
    run_to(&mut b, 10_025); // between two samples
    b = round_trip(b, dir.path());
    run_to(&mut b, 20_000);
    assert_eq!(a.current_stage(), Some(StageKind::Load));
    let curve = |sim: &Simulation| -> Vec<[u64; 3]> {
        let c = sim.curve().unwrap();
        c.samples
            .iter()
            .map(|x| [x.step, x.strain.to_bits(), x.stress.to_bits()])
            .collect()
    };
    assert_eq!(curve(&a).len(), 400, "a sample every 50 steps");
    assert_eq!(curve(&a), curve(&b));
    assert_identical(&a, &b);
}

/// Heat and thermal expansion (`physics.heat`): the thermal state comes back and the run
/// continues bit-for-bit across remeshes. On a branch where the heat stage is not wired yet
/// the scene refuses `physics.heat`; then this test checks that refusal instead.
#[test]
fn heat_run_resumes_bit_for_bit() {
    let text =
        "[specimen]\nwidth = 0.010\nheight = 0.010\nseed = 1\n[walls]\np1 = 20e6\np2 = 20e6\n\
                [injection]\npressure = 90e6\ntemperature = 277.15\nslot_width = 5e-4\n\
                [initial]\npore_pressure = 15e6\nrock_temperature = 343.15\n\
                [time]\nflow_scheme = \"explicit\"\n[run]\ndt = 1e-8\n\
                [network]\nremesh_motion = 0.002\n\
                [physics]\nheat = true\nthermal_expansion = true\n";
    let s = match Scene::from_toml(text, "heat.toml", Path::new(".")) {
        Ok(s) => s,
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains("physics.heat"), "{msg}");
            eprintln!("heat stage not wired on this branch: {msg}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let mut a = Simulation::from_scene(&s).unwrap();
    let start = confine(&mut a);
    let mut b = twin(&a);
    let end = start + 4_000;
    run_to(&mut a, end);
    let mut remeshes_at_restore = Vec::new();
    for at in [start + 150, start + 450] {
        run_to(&mut b, at);
        b = round_trip(b, dir.path());
        remeshes_at_restore.push(b.coupled().unwrap().remeshes());
    }
    run_to(&mut b, end);
    let r_end = b.coupled().unwrap().remeshes();
    assert!(
        r_end > remeshes_at_restore[1] && remeshes_at_restore[1] > 0,
        "{remeshes_at_restore:?} then {r_end}"
    );
    // The whole state's bytes include the thermal state (temperatures, energies, ledger).
    assert_identical(&a, &b);
}

/// Damaged files: each a clear error naming the file, none a panic.
#[test]
fn bad_checkpoints_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulation::from_scene(&scene("explicit")).unwrap();
    let good = dir.path().join("good.ckpt");
    write_checkpoint(&sim, &good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let name = |n: &str| dir.path().join(n);
    let write = |n: &str, b: &[u8]| {
        std::fs::write(name(n), b).unwrap();
        name(n)
    };
    let err = |p: &Path| {
        let e = read_checkpoint(p).expect_err("must be refused");
        let msg = e.to_string();
        eprintln!("{msg}"); // shown with --nocapture: the messages quoted in docs/output.md
        assert!(msg.contains(&p.display().to_string()), "{msg}");
        (e, msg)
    };

    let (e, msg) = err(&name("missing.ckpt"));
    assert!(matches!(e, HfError::CheckpointRead { .. }), "{msg}");

    let (e, msg) = err(&write("text.ckpt", b"[specimen]\nwidth = 0.01\n"));
    assert!(matches!(e, HfError::NotACheckpoint { .. }), "{msg}");
    let (e, _) = err(&write("empty.ckpt", b""));
    assert!(matches!(e, HfError::NotACheckpoint { .. }));

    // Cut anywhere: inside the header, at its end, in the middle of the payload, one byte short.
    for cut in [10, 20, bytes.len() / 2, bytes.len() - 1] {
        let (e, msg) = err(&write("cut.ckpt", &bytes[..cut]));
        assert!(
            matches!(e, HfError::CheckpointTruncated { .. }),
            "cut at {cut}: {msg}"
        );
        assert!(msg.contains("truncated"), "{msg}");
    }

    let mut v = bytes.clone();
    v[8] = 99; // format version 99
    let (e, msg) = err(&write("version.ckpt", &v));
    assert!(
        matches!(e, HfError::CheckpointVersion { format: 99, .. }),
        "{msg}"
    );
    assert!(msg.contains("format version 99"), "{msg}");

    let mut v = bytes.clone();
    let mid = v.len() / 2;
    v[mid] ^= 0x40; // one flipped bit in the payload
    let (e, msg) = err(&write("flip.ckpt", &v));
    assert!(matches!(e, HfError::CheckpointCorrupt { .. }), "{msg}");
    assert!(msg.contains("CRC"), "{msg}");

    let mut v = bytes.clone();
    v.extend_from_slice(b"junk");
    let (e, msg) = err(&write("long.ckpt", &v));
    assert!(matches!(e, HfError::CheckpointCorrupt { .. }), "{msg}");

    // Garbage with the right header and a matching checksum: the decoder refuses it.
    let head = bytes.len() - payload_len(&bytes);
    let mut v = bytes[..head].to_vec();
    let junk: Vec<u8> = (0..1000u32).map(|i| (i * 7919 % 251) as u8).collect();
    let n = v.len();
    v[n - 12..n - 4].copy_from_slice(&(junk.len() as u64).to_le_bytes());
    v[n - 4..].copy_from_slice(&crc32(&junk).to_le_bytes());
    v.extend_from_slice(&junk);
    let (e, msg) = err(&write("garbage.ckpt", &v));
    assert!(matches!(e, HfError::CheckpointCorrupt { .. }), "{msg}");

    // A failed write leaves no file behind: the directory does not exist.
    let e = write_checkpoint(&sim, &dir.path().join("no/such/dir/x.ckpt")).unwrap_err();
    assert!(e.to_string().contains("no/such/dir"), "{e}");

    // Written by another porefrac version (same format version): refused, naming it.
    let mut v = bytes.clone();
    let vlen = u16::from_le_bytes([v[12], v[13]]) as usize;
    v[14 + vlen - 1] = b'9';
    let (e, msg) = err(&write("other.ckpt", &v));
    assert!(
        matches!(e, HfError::CheckpointVersion { format, .. } if format == CHECKPOINT_VERSION),
        "{msg}"
    );

    // A stale temporary file from a crash is replaced, and the rename removes it.
    let tmp = hf::output::tmp_path(&good);
    std::fs::write(&tmp, b"partial").unwrap();
    write_checkpoint(&sim, &good).unwrap();
    assert!(!tmp.exists());
    // A temporary file that cannot be created: an error naming it, the old checkpoint intact.
    std::fs::create_dir(&tmp).unwrap();
    let e = write_checkpoint(&sim, &good).unwrap_err();
    assert!(matches!(e, HfError::Write { .. }), "{e}");
    assert!(e.to_string().contains("good.ckpt.tmp"), "{e}");
    std::fs::remove_dir(&tmp).unwrap();

    // The good file still reads.
    assert_eq!(
        fingerprint(&read_checkpoint(&good).unwrap()),
        fingerprint(&sim)
    );
}

/// Payload length from the header (8 magic + 4 version + 2 + n version + 8 length + 4 CRC).
fn payload_len(bytes: &[u8]) -> usize {
    let vlen = u16::from_le_bytes([bytes[12], bytes[13]]) as usize;
    let at = 14 + vlen;
    u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize
}

/// CRC-32 (IEEE, reflected, polynomial 0xEDB88320), bitwise: an independent check of the
/// header's checksum field.
fn crc32(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Size and write time of a checkpoint of the reference specimen (examples/reference.toml) once
/// confinement is done and the pore mesh is built; for docs/output.md. Slow (the whole
/// confinement): `cargo test -p porefrac-hf --release --test checkpoint -- --ignored`.
#[test]
#[ignore = "measurement for the docs, minutes of confinement"]
fn reference_checkpoint_cost() {
    let dir = tempfile::tempdir().unwrap();
    let mut sim = Simulation::from_scene(&Scene::reference().unwrap()).unwrap();
    let t = std::time::Instant::now();
    let steps = confine(&mut sim);
    let confine_s = t.elapsed().as_secs_f64();
    let path = dir.path().join("ref.ckpt");
    let mut times = Vec::new();
    for _ in 0..5 {
        let t = std::time::Instant::now();
        write_checkpoint(&sim, &path).unwrap();
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let t = std::time::Instant::now();
    let back = read_checkpoint(&path).unwrap();
    let read_s = t.elapsed().as_secs_f64();
    assert_eq!(fingerprint(&back), fingerprint(&sim));
    let size = std::fs::metadata(&path).unwrap().len();
    let c = sim.coupled().unwrap();
    eprintln!(
        "reference after confinement: {} grains, {} VPs, {steps} steps ({confine_s:.1} s); \
         checkpoint {size} bytes, write median {:.4} s (min {:.4}, max {:.4}), read {read_s:.4} s",
        sim.world().len(),
        c.mesh().n_vp(),
        times[2],
        times[0],
        times[4]
    );
}
