//! Runs the `model` bin on QEMU's mps2-an386 Cortex-M4F and checks it against the host:
//! the f32 state bit-identical at every 100th tick, the whole output equal to
//! `expected/model.txt`, and the instruction budget of one RK4 step.
//!
//! Skips (printing `SKIPPED`) when `qemu-system-arm` is not installed, unless
//! `HIL_QEMU_REQUIRED=1` (CI sets it), then it fails. The test never writes an expected file:
//! each run's output goes to `target/qemu-out/`, and `scripts/bless-qemu.sh` shows the diff
//! and copies it over.

use hil_tests_qemu::{
    paper_case_model, state_line, StateLine, MODEL_STACK_LIMIT, PRINT_EVERY, RK4_STEP_BUDGET, TICKS,
};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const TARGET: &str = "thumbv7em-none-eabihf";
/// `-icount shift=0`: one guest instruction = 1 ns of virtual time, so SysTick counts
/// instructions deterministically.
const QEMU_ARGS: &[&str] = &[
    "-M",
    "mps2-an386",
    "-cpu",
    "cortex-m4",
    "-icount",
    "shift=0",
    "-semihosting-config",
    "enable=on,target=native",
    "-nographic",
    "-monitor",
    "none",
    "-serial",
    "none",
];
const QEMU_TIMEOUT: Duration = Duration::from_secs(120);

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("workspace root")
}

fn qemu_available() -> bool {
    Command::new("qemu-system-arm")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Builds `bin` for the Cortex-M4F in a target directory of its own (the outer `cargo test`
/// may hold the lock on the usual one) and returns the ELF. With `HIL_QEMU_BIN_DIR` set
/// (scripts/test-all.sh builds the bins there first, sharing the board image's build) the
/// ELF is taken from that directory instead, and must be there.
fn build_target_bin(bin: &str) -> PathBuf {
    if let Some(dir) = std::env::var_os("HIL_QEMU_BIN_DIR") {
        let elf = Path::new(&dir).join(bin);
        assert!(elf.is_file(), "HIL_QEMU_BIN_DIR: no {TARGET} bin `{bin}` at {}", elf.display());
        return elf;
    }
    let target_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("qemu-build");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(workspace_root())
        .args(["build", "-q", "-p", "hil-tests-qemu", "--release", "--target", TARGET, "--bin", bin])
        .arg("--target-dir")
        .arg(&target_dir)
        .status()
        .expect("run cargo build");
    assert!(status.success(), "cargo build of the {TARGET} bin `{bin}` failed");
    target_dir.join(TARGET).join("release").join(bin)
}

/// Runs the ELF under QEMU; returns (exit status success, stdout).
fn run_qemu(elf: &Path) -> (bool, String) {
    let mut child = Command::new("qemu-system-arm")
        .args(QEMU_ARGS)
        .arg("-kernel")
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start qemu-system-arm");
    let mut stdout = child.stdout.take().expect("piped stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().expect("wait for qemu") {
            break st;
        }
        if start.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("qemu-system-arm did not finish within {QEMU_TIMEOUT:?} (a hang on the target?)");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = reader.join().expect("reader thread").expect("qemu stdout is UTF-8");
    (status.success(), out)
}

fn parse_state_line(line: &str) -> Option<StateLine> {
    let mut it = line.strip_prefix("tick ")?.split(' ');
    let tick = it.next()?.parse().ok()?;
    let mut bits = [0u32; 10];
    for b in bits.iter_mut() {
        *b = u32::from_str_radix(it.next()?, 16).ok()?;
    }
    it.next().is_none().then_some(StateLine { tick, bits })
}

/// The same run on the host: the lines the target must print.
fn host_state_lines() -> Vec<StateLine> {
    let (mut model, inputs) = paper_case_model();
    let mut lines = vec![state_line(0, &model.state().to_array())];
    while model.tick() < TICKS {
        model.step(&inputs).expect("paper case steps without a fault");
        if model.tick().is_multiple_of(PRINT_EVERY) {
            lines.push(state_line(model.tick(), &model.state().to_array()));
        }
    }
    lines
}

/// The numbers after `key` on the line that starts with `prefix`.
fn field(out: &str, prefix: &str, key: &str) -> u64 {
    let line = out.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("no `{prefix}` line"));
    let rest = line.split(key).nth(1).unwrap_or_else(|| panic!("no `{key}` in `{line}`"));
    rest.split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("bad `{key}` in `{line}`"))
}

fn llvm_size(elf: &Path) -> Option<String> {
    let sysroot = Command::new("rustc").args(["--print", "sysroot"]).output().ok()?;
    let sysroot = String::from_utf8(sysroot.stdout).ok()?;
    let tool = Path::new(sysroot.trim()).join("lib/rustlib/x86_64-unknown-linux-gnu/bin/llvm-size");
    let out = Command::new(tool).arg(elf).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).into_owned())
}

/// False (after printing SKIPPED) when QEMU is missing and not required.
fn qemu_or_skip() -> bool {
    if qemu_available() {
        return true;
    }
    if std::env::var("HIL_QEMU_REQUIRED").is_ok_and(|v| v == "1") {
        panic!("qemu-system-arm not found and HIL_QEMU_REQUIRED=1 (apt-get install qemu-system-arm)");
    }
    println!("SKIPPED: qemu-system-arm not found; install it (apt-get install qemu-system-arm) to run the on-target test");
    false
}

/// Builds and runs `bin`, prints its output and keeps it in `target/qemu-out/<bin>.txt`
/// (`scripts/bless-qemu.sh` shows the diff and copies it over `expected/`; the test itself
/// never writes an expected file).
fn run_bin(bin: &str) -> (PathBuf, bool, String, PathBuf) {
    let elf = build_target_bin(bin);
    let (ok, out) = run_qemu(&elf);
    print!("{out}");
    let out_dir = workspace_root().join("target/qemu-out");
    std::fs::create_dir_all(&out_dir).expect("create target/qemu-out");
    std::fs::write(out_dir.join(format!("{bin}.txt")), &out).expect("write the run's output");
    let expected_path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("expected/{bin}.txt"));
    (elf, ok, out, expected_path)
}

fn check_expected(expected_path: &Path, out: &str) {
    let expected = std::fs::read_to_string(expected_path).unwrap_or_else(|e| {
        panic!("{}: {e} (bless it: bash scripts/bless-qemu.sh)", expected_path.display())
    });
    if expected != out {
        let first = expected.lines().zip(out.lines()).position(|(a, b)| a != b);
        panic!(
            "output differs from {} (first differing line {:?}; if the change is intended, review and bless it: bash scripts/bless-qemu.sh)",
            expected_path.display(),
            first.map(|i| i + 1)
        );
    }
}

fn check_calibration(out: &str, line: &str) {
    let insns = field(out, "calibration loop", "loop");
    let counts = field(out, "calibration loop", "=");
    let per = field(out, line, "resolution");
    assert!(
        counts > 0 && insns == counts * per,
        "SysTick calibration not exact: {insns} insns in {counts} counts"
    );
}

/// The host's run of the script: its state lines (with `prefix`) and the controller at the end.
fn host_controller_run(
    assists: bool,
    prefix: &str,
) -> (Vec<String>, firmware::Controller<hil_tests_qemu::emu::Emu>, [u32; 2]) {
    use hil_tests_qemu::emu::{scripted_controller_with, scripted_tick, ControllerLine, CONTROLLER_TICKS};
    let mut c = scripted_controller_with(assists);
    let mut host = vec![format!("{prefix}{}", ControllerLine::of(&c))];
    let (mut landed_ticks, mut slack_ticks) = (0u32, 0u32);
    while c.ticks() < CONTROLLER_TICKS {
        scripted_tick(&mut c);
        let k = c.model().contact();
        landed_ticks += u32::from(k.landed);
        slack_ticks += u32::from(k.landed && k.slack);
        if c.ticks().is_multiple_of(PRINT_EVERY) {
            host.push(format!("{prefix}{}", ControllerLine::of(&c)));
        }
    }
    (host, c, [landed_ticks, slack_ticks])
}

/// One pass of the controller bin's output (lines with `prefix`): bit-equal to the host's,
/// within the instruction and stack budgets.
fn check_controller_pass(out: &str, assists: bool, prefix: &str) {
    use hil_tests_qemu::emu::{
        tick_budget_share, CONTROLLER_STACK_LIMIT, CONTROLLER_TICKS, M4F_CYCLES_PER_INSTRUCTION,
        TICK_MEAN_BUDGET, TICK_WORST_BUDGET,
    };
    let (host, c, [landed_ticks, slack_ticks]) = host_controller_run(assists, prefix);
    if !assists {
        // The count covers the elastic model: the script lands, slackens the rope and lifts off.
        assert_eq!(c.model().contact().touchdowns, 1);
        assert!(landed_ticks > 200 && slack_ticks > 100, "landed {landed_ticks} ticks, slack {slack_ticks}");
        assert!(!c.model().contact().elastic, "lifted off again");
    } else {
        // Soft landing slows the script's 2 s of lowering to the landing speed over the
        // stack, which it then does not reach.
        assert_eq!(c.model().contact().touchdowns, 0);
    }
    let tick_prefix = format!("{prefix}tick ");
    let target: Vec<&str> = out.lines().filter(|l| l.starts_with(&tick_prefix)).collect();
    for (h, t) in host.iter().zip(&target) {
        assert_eq!(h, t, "target Controller differs from the host build");
    }
    assert_eq!(target.len(), host.len(), "target printed {} state lines, host {}", target.len(), host.len());
    // The script really moves the crane: the trolley travelled and the rope shortened.
    let end = c.model().state();
    assert!(end.x() > 1.0 && end.l() < 19.5, "scripted move did not move the crane: {end:?}");
    let s = c.snapshot();
    assert_eq!(s.assists.sway && s.assists.positioning && s.assists.soft_landing, assists, "{:?}", s.assists);

    let stack = field(out, &format!("{prefix}stack high water"), "water:");
    assert!(stack <= CONTROLLER_STACK_LIMIT, "stack high water {stack} B over {CONTROLLER_STACK_LIMIT} B");
    let insns = format!("{prefix}full-tick insns");
    check_calibration(out, &insns);
    assert_eq!(field(out, &insns, "ticks"), CONTROLLER_TICKS);
    assert_eq!(field(out, &format!("{prefix}counters"), "model_faults"), 0);
    let mean = field(out, &insns, "mean");
    let max = field(out, &insns, "max");
    let share = |n: u64| 100.0 * tick_budget_share(u32::try_from(n).unwrap_or(u32::MAX));
    println!(
        "{prefix}full tick: mean {mean}, worst {max} instructions (budgets {TICK_MEAN_BUDGET}, {TICK_WORST_BUDGET}); \
         at {M4F_CYCLES_PER_INSTRUCTION} cycles per instruction {:.1} % / {:.1} % of the 1 ms period (budget {:.1} %)",
        share(mean),
        share(max),
        share(u64::from(TICK_WORST_BUDGET))
    );
    assert!(
        mean <= TICK_MEAN_BUDGET as u64,
        "{prefix}mean full tick {mean} instructions over its budget {TICK_MEAN_BUDGET}"
    );
    assert!(
        max <= TICK_WORST_BUDGET as u64,
        "{prefix}worst full tick {max} instructions (mean {mean}) over its budget {TICK_WORST_BUDGET}"
    );
}

#[test]
fn controller_on_cortex_m4f_matches_host_bit_for_bit() {
    if !qemu_or_skip() {
        return;
    }
    let (elf, ok, out, expected_path) = run_bin("controller");
    assert!(ok, "the target run exited with failure; output above");
    check_controller_pass(&out, false, "");
    // The same script with every assist on (and the instructor's frame): the budgets hold.
    check_controller_pass(&out, true, "assists ");
    if let Some(size) = llvm_size(&elf) {
        print!("llvm-size:\n{size}");
    }
    check_expected(&expected_path, &out);
}

#[test]
fn model_on_cortex_m4f_matches_host_bit_for_bit() {
    if !qemu_or_skip() {
        return;
    }
    let (elf, ok, out, expected_path) = run_bin("model");
    assert!(ok, "the target run exited with failure (panic or model fault); output above");

    // 1. Bit-identical state at every 100th tick.
    let target: Vec<StateLine> = out
        .lines()
        .filter(|l| l.starts_with("tick "))
        .map(|l| parse_state_line(l).unwrap_or_else(|| panic!("malformed state line `{l}`")))
        .collect();
    let host = host_state_lines();
    assert_eq!(host.len() as u64, TICKS / PRINT_EVERY + 1);
    for (h, t) in host.iter().zip(&target) {
        assert_eq!(h, t, "target state differs from the host f32 build at tick {}", h.tick);
    }
    assert_eq!(target.len(), host.len(), "target printed {} state lines, host {}", target.len(), host.len());

    // 2. SysTick counts instructions: the known loop must come out exact.
    check_calibration(&out, "rk4 step insns");

    // 3. The budget, mean and worst case.
    let steps = field(&out, "rk4 step insns", "steps");
    let mean = field(&out, "rk4 step insns", "mean");
    let max = field(&out, "rk4 step insns", "max");
    assert_eq!(steps, TICKS);
    assert!(
        mean <= RK4_STEP_BUDGET as u64,
        "mean {mean} instructions per RK4 step over the budget {RK4_STEP_BUDGET}"
    );
    assert!(
        max <= RK4_STEP_BUDGET as u64,
        "worst RK4 step {max} instructions over the budget {RK4_STEP_BUDGET}"
    );
    let stack = field(&out, "stack high water", "water:");
    assert!(stack <= MODEL_STACK_LIMIT, "stack high water {stack} B over {MODEL_STACK_LIMIT} B");

    // 4. Flash and RAM of the image, beside the counts.
    if let Some(size) = llvm_size(&elf) {
        print!("llvm-size:\n{size}");
    }

    // 5. The whole output against the checked-in file (RTIC's way).
    check_expected(&expected_path, &out);
}

/// The logic crates' functions in the target image, with any call they make into a panic
/// entry point (bounds checks, `unwrap`, `clamp`'s assert, ...). Needs llvm-objdump from the
/// `llvm-tools` component.
fn panic_calls(elf: &Path) -> Option<Vec<String>> {
    let sysroot = Command::new("rustc").args(["--print", "sysroot"]).output().ok()?;
    let sysroot = String::from_utf8(sysroot.stdout).ok()?;
    let tool = Path::new(sysroot.trim()).join("lib/rustlib/x86_64-unknown-linux-gnu/bin/llvm-objdump");
    let out = Command::new(tool).args(["-d", "--demangle", "--no-show-raw-insn"]).arg(elf).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let logic = ["<firmware::", "<model_core::", "<protocol::", "<heapless::", "<nalgebra::"];
    let panics = [
        "core::panicking::",
        "core::slice::index::",
        "core::option::unwrap_failed",
        "core::result::unwrap_failed",
    ];
    let mut current = "";
    let mut found = Vec::new();
    for line in text.lines() {
        if line.ends_with(">:") {
            current = line;
        } else if logic.iter().any(|l| current.contains(l))
            && line.contains("\tbl")
            && panics.iter().any(|p| line.contains(p))
        {
            found.push(format!("{current} {}", line.trim()));
        }
    }
    Some(found)
}

#[test]
fn the_target_logic_has_no_panic_path() {
    // Builds the image; QEMU is not needed.
    let elf = build_target_bin("controller");
    match panic_calls(&elf) {
        Some(found) => assert!(found.is_empty(), "panic paths in the no_std logic:\n{}", found.join("\n")),
        None => {
            assert!(
                std::env::var("HIL_QEMU_REQUIRED").is_err(),
                "llvm-objdump (rustup component llvm-tools) missing"
            );
            println!("SKIPPED: llvm-objdump not found (rustup component add llvm-tools)");
        }
    }
}
