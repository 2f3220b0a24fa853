//! Phase A: model-core's f32 paper case for 10 000 ticks on the Cortex-M4F under QEMU.
//! Prints the state bits every 100th tick and the instructions per RK4 step.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {}

#[cfg(target_os = "none")]
mod mcu {
    use cortex_m_rt::entry;
    use cortex_m_semihosting::hprintln;
    use hil_tests_qemu::target::{self, Stats};
    use hil_tests_qemu::{paper_case_model, state_line, PRINT_EVERY, TICKS};
    use model_core::{Inputs, Model};
    use panic_semihosting as _;

    #[inline(never)]
    fn step(m: &mut Model<f32>, i: &Inputs<f32>) -> bool {
        m.step(i).is_ok()
    }

    fn print_state(m: &Model<f32>) {
        hprintln!("{}", state_line(m.tick(), &m.state().to_array()));
    }

    #[entry]
    fn main() -> ! {
        target::paint_stack();
        target::start_systick();
        hprintln!("hil-tests-qemu model: paper case f32, {} ticks", TICKS);
        const N: u32 = 100_000;
        let cal = target::measure_known_loop(N);
        hprintln!("calibration loop {} insns = {} systick counts", target::known_loop_insns(N), cal);
        let per_count = target::known_loop_insns(N) / cal.max(1);

        let (mut model, inputs) = paper_case_model();
        print_state(&model);
        let mut stats = Stats::default();
        let mut ok = true;
        while model.tick() < TICKS {
            let t0 = target::now();
            let r = step(&mut model, &inputs);
            let t1 = target::now();
            if !r {
                hprintln!("step failed at tick {}: {:?}", model.tick(), model.faults());
                ok = false;
                break;
            }
            stats.add(target::elapsed(t0, t1) * per_count);
            if model.tick().is_multiple_of(PRINT_EVERY) {
                print_state(&model);
            }
        }
        hprintln!(
            "rk4 step insns: steps {} min {} mean {} max {} at step {} (systick resolution {} insns)",
            stats.n,
            stats.min,
            stats.sum / stats.n.max(1) as u64,
            stats.max,
            stats.argmax + 1,
            per_count
        );
        hprintln!("stack high water: {} bytes", target::stack_high_water());
        target::exit(ok)
    }
}
