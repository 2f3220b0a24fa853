//! MCU-only support: SysTick instruction counting under `-icount shift=0` and the stack
//! high-water mark.
//!
//! Counting: with `-icount shift=0` QEMU advances virtual time by exactly 1 ns per guest
//! instruction, and SysTick (CLKSOURCE = processor clock) decrements at the mps2 CPU clock
//! against that virtual time. [`calibrate`] measures a loop of a known number of
//! instructions to find instructions per SysTick count rather than assuming it.

use core::arch::asm;

const SYST_CSR: *mut u32 = 0xE000_E010 as *mut u32;
const SYST_RVR: *mut u32 = 0xE000_E014 as *mut u32;
const SYST_CVR: *mut u32 = 0xE000_E018 as *mut u32;
const MASK: u32 = 0x00FF_FFFF;

/// Starts SysTick free-running from the processor clock, no interrupt.
pub fn start_systick() {
    // SAFETY: SysTick registers of the Cortex-M4 SCS; this program is their only user.
    unsafe {
        SYST_RVR.write_volatile(MASK);
        SYST_CVR.write_volatile(0);
        SYST_CSR.write_volatile(0b101); // ENABLE | CLKSOURCE = processor clock
    }
}

/// The current SysTick value. Inline assembly (not a volatile read) so that it is also a
/// compiler barrier: no work is moved into or out of a measured interval.
#[inline(always)]
pub fn now() -> u32 {
    let v: u32;
    // SAFETY: a plain load from the SysTick current-value register.
    unsafe {
        asm!("ldr {v}, [{a}]", v = out(reg) v, a = in(reg) SYST_CVR, options(nostack, preserves_flags))
    };
    v
}

/// SysTick counts from `start` to `end` (it counts down, 24 bits).
#[inline(always)]
pub fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & MASK
}

/// Instructions in [`known_loop`] for `n` iterations, as written in its assembly.
pub const fn known_loop_insns(n: u32) -> u32 {
    2 * n
}

/// Exactly `2·n` instructions (n ≥ 1): `subs`/`bne` n times.
#[inline(always)]
pub fn known_loop(n: u32) {
    // SAFETY: register-only loop.
    unsafe {
        asm!(
            "2:",
            "subs {n}, #1",
            "bne 2b",
            n = inout(reg) n => _,
            options(nostack, nomem),
        )
    };
}

/// SysTick counts taken by `known_loop(n)`.
pub fn measure_known_loop(n: u32) -> u32 {
    let t0 = now();
    known_loop(n);
    let t1 = now();
    elapsed(t0, t1)
}

extern "C" {
    // cortex-m-rt: first address after .bss/.uninit, and the initial stack pointer.
    static __sheap: u32;
    static _stack_start: u32;
}

/// The word the free stack is painted with.
pub const PAINT: u32 = 0xC0DE_5AFE;

/// The stack region: lowest address it may reach, and its top.
fn stack_bounds() -> (*mut u32, *mut u32) {
    // Linker symbols: only their addresses are taken.
    (core::ptr::addr_of!(__sheap) as *mut u32, core::ptr::addr_of!(_stack_start) as *mut u32)
}

/// Paints the unused stack (from the end of static data up to 256 bytes below the current
/// stack pointer) with [`PAINT`]. Call once, early in `main`.
pub fn paint_stack() {
    let (lo, _) = stack_bounds();
    let sp = cortex_m::register::msp::read() as usize;
    let hi = ((sp - 256) & !3) as *mut u32;
    let mut p = lo;
    while p < hi {
        // SAFETY: between the end of static data and below the live stack frames: unused RAM.
        unsafe {
            p.write_volatile(PAINT);
            p = p.add(1);
        }
    }
}

/// Bytes of stack ever used: from the top down to the lowest word no longer [`PAINT`]ed.
pub fn stack_high_water() -> usize {
    let (lo, top) = stack_bounds();
    let mut p = lo;
    // SAFETY: reads within the painted RAM region, below the stack top.
    while p < top && unsafe { p.read_volatile() } == PAINT {
        p = unsafe { p.add(1) };
    }
    top as usize - p as usize
}

/// Ends the QEMU run with the given status.
pub fn exit(ok: bool) -> ! {
    use cortex_m_semihosting::debug;
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    #[allow(clippy::empty_loop)]
    loop {}
}

/// Running min / sum / max of per-step counts.
#[derive(Clone, Copy, Debug)]
pub struct Stats {
    pub min: u32,
    pub max: u32,
    pub sum: u64,
    pub n: u32,
    /// Index (0-based) of the first sample equal to `max`.
    pub argmax: u32,
}

impl Default for Stats {
    fn default() -> Self {
        Stats { min: u32::MAX, max: 0, sum: 0, n: 0, argmax: 0 }
    }
}

impl Stats {
    pub fn add(&mut self, v: u32) {
        self.min = self.min.min(v);
        if v > self.max {
            self.max = v;
            self.argmax = self.n;
        }
        self.sum += v as u64;
        self.n += 1;
    }
}

extern "C" {
    fn DefaultHandler();
}

/// The device interrupt vectors. The `firmware` dependency brings the STM32 PAC into the
/// graph, which switches on cortex-m-rt's `device` feature: cortex-m-rt then expects the
/// device crate to supply `__INTERRUPTS`. This image is for mps2-an386 (32 external IRQs,
/// none enabled), so every entry is cortex-m-rt's `DefaultHandler`.
#[link_section = ".vector_table.interrupts"]
#[no_mangle]
#[used]
pub static __INTERRUPTS: [unsafe extern "C" fn(); 32] = [DefaultHandler; 32];
