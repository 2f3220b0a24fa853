//! Rust encodes -> candump -L log -> cantools decodes with crane.dbc and python-can reads it.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::Command;

use host_bridge::candump::format_line;
use protocol::*;

fn json_value(v: SignalValue) -> String {
    match v {
        SignalValue::Enum { name, .. } => format!("{name:?}"),
        v => format!("{:?}", v.as_f64()),
    }
}

/// One expectation line: the frame, the values Rust put in (`input`) and decoded (`rust`).
fn expect<M: CanMessage>(input: &M, frame: &Frame, clamped: Clamped, time: f64) -> String {
    let decoded = M::decode(frame).expect("own frame decodes");
    let mut inputs = Vec::new();
    input.for_each_signal(|_, v| inputs.push(v));
    let mut sigs = Vec::new();
    let mut i = 0;
    decoded.for_each_signal(|info, v| {
        // Counter and CRC are filled by seal() after encoding: the frame is the input there.
        let inp = if M::E2E && (info.field == "crc" || info.field == "counter") {
            v
        } else {
            inputs[i]
        };
        sigs.push(format!(
            "{:?}: {{\"rust\": {}, \"input\": {}, \"factor\": {:?}, \"min\": {:?}, \"max\": {:?}, \"clamped\": {}}}",
            info.name,
            json_value(v),
            json_value(inp),
            info.factor,
            info.min,
            info.max,
            clamped.0 & (1 << i) != 0
        ));
        i += 1;
    });
    let hex: String = frame.payload().iter().map(|b| format!("{b:02X}")).collect();
    format!(
        "{{\"id\": {}, \"data\": {hex:?}, \"time\": {time:?}, \"name\": {:?}, \"e2e\": {}, \"signals\": {{{}}}}}",
        frame.id,
        M::NAME,
        M::E2E,
        sigs.join(", ")
    )
}

struct Out {
    log: String,
    exp: String,
    t: f64,
}

impl Out {
    fn add<M: CanMessage>(&mut self, m: &M) {
        let (f, c) = m.encode_checked();
        self.push(m, f, c);
    }
    fn add_sealed<M: CanMessage>(&mut self, m: &M, tx: &mut TxCounter) {
        let (mut f, c) = m.encode_checked();
        tx.seal(&mut f);
        self.push(m, f, c);
    }
    fn push<M: CanMessage>(&mut self, m: &M, f: Frame, c: Clamped) {
        self.t += 0.001_25;
        let t = (self.t * 1e6).round() / 1e6;
        writeln!(self.log, "{}", format_line(t, "vcan0", &f)).unwrap();
        writeln!(self.exp, "{}", expect(m, &f, c, t)).unwrap();
    }
}

#[test]
fn cantools_and_python_can_read_what_rust_writes() {
    let mut o = Out { log: String::new(), exp: String::new(), t: 1_700_000_000.0 };
    let mut hb = TxCounter::new();
    let mut cmd = TxCounter::new();
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut rnd = |lo: f32, hi: f32| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        lo + (hi - lo) * ((x >> 11) as f64 / (1u64 << 53) as f64) as f32
    };
    for k in 0..40u8 {
        let c = k & 0x0F;
        o.add_sealed(&HostHeartbeat { state: HostState::Recording, ..Default::default() }, &mut hb);
        o.add_sealed(
            &InstructorCmd {
                wind_mean: rnd(0.0, 50.0),
                wind_dir: rnd(0.0, 6.2),
                gust: rnd(0.0, 1.0),
                reset: k % 7 == 0,
                freeze: k % 3 == 0,
                scenario: k,
                fault_inject: (u16::from(k) * 97) & inject::ALL,
                assists: assist_bits([k % 2 == 0, k % 3 == 2, k % 5 == 2]),
                ..Default::default()
            },
            &mut cmd,
        );
        o.add(&CtrlStatus {
            mode: [CtrlMode::PowerOn, CtrlMode::Running, CtrlMode::EStop, CtrlMode::Fault]
                [usize::from(k % 4)],
            faults: u16::from(k) * 1234,
            alarms: !u16::from(k),
            cpu_load: rnd(0.0, 100.0),
            frozen: k % 2 == 0,
            host_ok: true,
            state_seq: u16::from(k) * 1000,
            assists: assist_bits([k % 2 == 1, k % 3 == 1, k % 5 == 1]),
        });
        o.add(&CtrlTiming {
            tick_counter: u32::from(k) * 100_000_007,
            overruns: u16::from(k),
            tick_time_max: 400 + u16::from(k),
        });
        o.add(&TrolleyState {
            x: rnd(-30.0, 80.0),
            xd: rnd(-4.0, 4.0),
            xd_ref: rnd(-4.0, 4.0),
            brake_open: k % 2 == 1,
            cycle: c,
        });
        o.add(&GantryState {
            y: rnd(-500.0, 500.0),
            yd: rnd(-1.0, 1.0),
            yd_ref: 0.0,
            brake_open: false,
            cycle: c,
        });
        o.add(&HoistState {
            l: rnd(2.0, 60.0),
            ld: rnd(-2.0, 2.0),
            tension: rnd(0.0, 700_000.0),
            brake_open: true,
            slack: k == 5,
            cycle: c,
        });
        o.add(&SwingState {
            phi: rnd(-0.5, 0.5),
            phid: rnd(-1.5, 1.5),
            theta: rnd(-0.5, 0.5),
            thetad: rnd(-1.5, 1.5),
            cycle: c,
        });
        o.add(&PayloadPos { x: rnd(-30.0, 80.0), y: rnd(-500.0, 500.0), z: rnd(-20.0, 60.0), cycle: c });
        o.add(&CylinderState {
            cmd: rnd(-0.06, 0.06),
            pos: rnd(-0.06, 0.06),
            vel: rnd(-0.3, 0.3),
            cue_acc: rnd(-20.0, 20.0),
            servo_enable: true,
            servo_ready: k % 5 != 0,
            homed: true,
            end_switch: false,
            cycle: c,
        });
        o.add(&LeverEcho {
            hoist: rnd(-1.0, 1.0),
            trolley: rnd(-1.0, 1.0),
            gantry: rnd(-1.0, 1.0),
            e_stop: k == 9,
            key: true,
            zero_ok: k > 2,
            cycle: c,
            ..Default::default()
        });
        o.add(&SpreaderState {
            landed: k % 2 == 0,
            aligned: k % 4 == 0,
            locked: k % 8 == 0,
            collision: false,
            lock_refused: k,
            align_err_x: rnd(-0.1, 0.1),
            align_err_y: rnd(-0.1, 0.1),
            target: 3,
        });
        o.add(&MoveScore {
            cycle_time: rnd(30.0, 200.0),
            max_swing: rnd(0.0, 0.3),
            residual_swing: rnd(0.0, 0.05),
            landing_speed: rnd(0.0, 1.0),
            align_error: rnd(0.0, 0.1),
            attempts: k % 4,
            collisions: k % 2,
            kind: if k % 2 == 0 { MoveKind::Pick } else { MoveKind::Place },
            hard_landing: k % 3 == 0,
            assists: assist_bits([k % 2 == 1, k % 3 == 1, k % 5 == 1]),
        });
    }
    // Saturated values: cantools must see the clamped bound.
    o.add(&SwingState { phi: 10.0, phid: -10.0, theta: f32::NAN, thetad: 0.0, cycle: 0 });
    o.add(&HoistState { l: -1.0, ld: 100.0, tension: 1.0e9, ..Default::default() });

    let dir = std::env::temp_dir().join(format!("hb-interop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (log, exp) = (dir.join("frames.log"), dir.join("expected.jsonl"));
    std::fs::write(&log, &o.log).unwrap();
    std::fs::write(&exp, &o.exp).unwrap();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dbc = root.join("../protocol/crane.dbc");
    let script = root.join("tests/cantools_interop.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(&dbc)
        .arg(&log)
        .arg(&exp)
        .output()
        .expect("python3 not found: run scripts/setup.sh");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}{stderr}");
    assert!(
        out.status.success(),
        "cantools/python-can interop failed (missing modules? run scripts/setup.sh):\n{stdout}\n{stderr}\nlog kept in {}",
        dir.display()
    );
    assert!(stdout.contains(", 0 failures"));
    let _ = std::fs::remove_dir_all(&dir);
}
