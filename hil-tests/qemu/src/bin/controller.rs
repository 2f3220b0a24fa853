//! Phase B: the real firmware Controller over emulated, scripted inputs (10 s: a landing on a
//! stack, slack rope, lift-off, trolley travel) on the Cortex-M4F under QEMU. Prints the model state, cylinder
//! command and cue bits every 100th tick and the instructions per full tick.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {}

#[cfg(target_os = "none")]
mod mcu {
    use cortex_m_rt::entry;
    use cortex_m_semihosting::hprintln;
    use hil_tests_qemu::emu::{scripted_controller, scripted_tick, ControllerLine, CONTROLLER_TICKS};
    use hil_tests_qemu::target::{self, Stats};
    use hil_tests_qemu::PRINT_EVERY;
    use panic_semihosting as _;

    #[entry]
    fn main() -> ! {
        target::paint_stack();
        target::start_systick();
        hprintln!("hil-tests-qemu controller: scripted move, {} ticks", CONTROLLER_TICKS);
        const N: u32 = 100_000;
        let cal = target::measure_known_loop(N);
        hprintln!("calibration loop {} insns = {} systick counts", target::known_loop_insns(N), cal);
        let per_count = target::known_loop_insns(N) / cal.max(1);

        let mut c = scripted_controller();
        hprintln!("{}", ControllerLine::of(&c));
        let mut stats = Stats::default();
        while c.ticks() < CONTROLLER_TICKS {
            let t0 = target::now();
            scripted_tick(&mut c);
            let t1 = target::now();
            stats.add(target::elapsed(t0, t1) * per_count);
            if c.ticks().is_multiple_of(PRINT_EVERY) {
                hprintln!("{}", ControllerLine::of(&c));
            }
        }
        let k = c.snapshot().counters;
        hprintln!("counters: overruns {} model_faults {}", k.overruns, k.model_faults);
        hprintln!(
            "full-tick insns: ticks {} min {} mean {} max {} at tick {} (systick resolution {} insns)",
            stats.n,
            stats.min,
            stats.sum / stats.n.max(1) as u64,
            stats.max,
            stats.argmax + 1,
            per_count
        );
        hprintln!("stack high water: {} bytes", target::stack_high_water());
        target::exit(true)
    }
}
