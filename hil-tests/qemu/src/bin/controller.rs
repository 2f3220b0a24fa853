//! Phase B: the real firmware Controller over emulated, scripted inputs (10 s: a landing on a
//! stack, slack rope, lift-off, trolley travel) on the Cortex-M4F under QEMU. Prints the model state, cylinder
//! command and cue bits every 100th tick and the instructions per full tick; then the same
//! script with every crane assist on, its lines prefixed `assists `.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {}

#[cfg(target_os = "none")]
mod mcu {
    use cortex_m_rt::entry;
    use cortex_m_semihosting::hprintln;
    use hil_tests_qemu::emu::{scripted_controller_with, scripted_tick, ControllerLine, CONTROLLER_TICKS};
    use hil_tests_qemu::target::{self, Stats};
    use hil_tests_qemu::PRINT_EVERY;
    use panic_semihosting as _;

    #[entry]
    fn main() -> ! {
        target::start_systick();
        hprintln!("hil-tests-qemu controller: scripted move, {} ticks", CONTROLLER_TICKS);
        const N: u32 = 100_000;
        let cal = target::measure_known_loop(N);
        hprintln!("calibration loop {} insns = {} systick counts", target::known_loop_insns(N), cal);
        let per_count = target::known_loop_insns(N) / cal.max(1);

        for (assists, p) in [(false, ""), (true, "assists ")] {
            target::paint_stack();
            let mut c = scripted_controller_with(assists);
            hprintln!("{}{}", p, ControllerLine::of(&c));
            let mut stats = Stats::default();
            // The worst tick of each slot of the 10 ms period (firmware::schedule).
            let mut slot_max = [0u32; 10];
            while c.ticks() < CONTROLLER_TICKS {
                let slot = (c.ticks() % 10) as usize;
                let t0 = target::now();
                scripted_tick(&mut c);
                let t1 = target::now();
                let n = target::elapsed(t0, t1) * per_count;
                stats.add(n);
                if let Some(m) = slot_max.get_mut(slot) {
                    *m = (*m).max(n);
                }
                if c.ticks().is_multiple_of(PRINT_EVERY) {
                    hprintln!("{}{}", p, ControllerLine::of(&c));
                }
            }
            let k = c.snapshot().counters;
            hprintln!("{}counters: overruns {} model_faults {}", p, k.overruns, k.model_faults);
            hprintln!(
                "{}full-tick insns: ticks {} min {} mean {} max {} at tick {} (systick resolution {} insns)",
                p,
                stats.n,
                stats.min,
                stats.sum / stats.n.max(1) as u64,
                stats.max,
                stats.argmax + 1,
                per_count
            );
            hprintln!("{}worst tick per slot 0-9: {:?}", p, slot_max);
            hprintln!("{}stack high water: {} bytes", p, target::stack_high_water());
        }
        target::exit(true)
    }
}
