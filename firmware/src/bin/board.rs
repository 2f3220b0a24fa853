//! The STM32F407 board image: binds the chip's peripherals to the [`firmware::io`] traits and
//! runs [`firmware::Controller::tick`] from a 1 kHz TIM2 interrupt. All logic is in the library.
//!
//! Built only for `thumbv7em-none-eabihf`; on the host this file is an empty `main`.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {}

#[cfg(target_os = "none")]
mod board {
    use core::cell::RefCell;
    use core::sync::atomic::{AtomicU16, Ordering};
    use cortex_m::interrupt::Mutex;
    use cortex_m_rt::entry;
    use defmt_rtt as _;
    use firmware::io::{Board, Clock, CylinderFeedback, Io, LeverAdc, Watchdog};
    use firmware::{Axes, Config, Controller};
    use panic_probe as _;
    use stm32f4xx_hal::{
        adc::{
            config::{AdcConfig, Dma, SampleTime, Scan, Sequence},
            Adc,
        },
        can::Can as HalCan,
        dma::{config::DmaConfig, PeripheralToMemory, Stream0, StreamsTuple, Transfer},
        gpio::{Input, Output, PushPull, PA6, PE0, PE1, PE2, PE3, PE4, PE5, PE6, PE7, PE8},
        pac::{self, interrupt, Interrupt, ADC1, CAN1, DMA2, TIM2, TIM3},
        prelude::*,
        timer::{CounterHz, Event, PwmChannel},
        watchdog::IndependentWatchdog,
    };

    /// Cylinder feedback (ADC1 rank 4), written by the lever ADC read of the same tick.
    static FEEDBACK_RAW: AtomicU16 = AtomicU16::new(2048);

    type AdcTransfer = Transfer<Stream0<DMA2>, 0, Adc<ADC1>, PeripheralToMemory, &'static mut [u16; 4]>;

    /// ADC1 scans PA0..PA3 into a DMA buffer; each tick takes the finished buffer and starts the
    /// next scan (4 × 144 cycles at 21 MHz ≈ 30 µs, long done by the next tick).
    pub struct AdcDma {
        transfer: AdcTransfer,
        spare: Option<&'static mut [u16; 4]>,
        last: [u16; 4],
    }

    impl LeverAdc for AdcDma {
        fn sample(&mut self) -> Axes<u16> {
            if let Some(buf) = self.spare.take() {
                match self.transfer.next_transfer(buf) {
                    Ok((done, _)) => {
                        self.last = *done;
                        self.spare = Some(done);
                    }
                    // Keep the last samples; the buffer comes back with the error.
                    Err(
                        stm32f4xx_hal::dma::DMAError::NotReady(b)
                        | stm32f4xx_hal::dma::DMAError::SmallBuffer(b)
                        | stm32f4xx_hal::dma::DMAError::Overrun(b),
                    ) => self.spare = Some(b),
                }
            }
            self.transfer.start(|adc| adc.start_conversion());
            FEEDBACK_RAW.store(self.last[3], Ordering::Relaxed);
            Axes::new(self.last[0], self.last[1], self.last[2])
        }
    }

    /// The servo's analog position output: 0…3.3 V over the ±60 mm stroke.
    pub struct Feedback;
    impl CylinderFeedback for Feedback {
        fn position(&mut self) -> f32 {
            let raw = f32::from(FEEDBACK_RAW.load(Ordering::Relaxed));
            (raw / 4095.0 - 0.5) * 0.120
        }
    }

    /// bxCAN behind the embedded-can traits, with protocol's frame type.
    pub struct CanBus(bxcan::Can<HalCan<CAN1>>);

    impl embedded_can::nb::Can for CanBus {
        type Frame = protocol::Frame;
        type Error = embedded_can::ErrorKind;

        fn transmit(&mut self, f: &protocol::Frame) -> nb::Result<Option<protocol::Frame>, Self::Error> {
            let id = bxcan::StandardId::new(f.id).ok_or(nb::Error::Other(embedded_can::ErrorKind::Other))?;
            let data =
                bxcan::Data::new(f.payload()).ok_or(nb::Error::Other(embedded_can::ErrorKind::Other))?;
            let status = self.0.transmit(&bxcan::Frame::new_data(id, data)).map_err(|e| match e {
                nb::Error::WouldBlock => nb::Error::WouldBlock,
                nb::Error::Other(never) => match never {},
            })?;
            Ok(status.dequeued_frame().and_then(from_bx))
        }

        fn receive(&mut self) -> nb::Result<protocol::Frame, Self::Error> {
            loop {
                match self.0.receive() {
                    // Extended or remote frames are not ours: skip them.
                    Ok(f) => {
                        if let Some(p) = from_bx(&f) {
                            return Ok(p);
                        }
                    }
                    Err(nb::Error::WouldBlock) => return Err(nb::Error::WouldBlock),
                    Err(nb::Error::Other(_)) => {
                        return Err(nb::Error::Other(embedded_can::ErrorKind::Overrun))
                    }
                }
            }
        }
    }

    fn from_bx(f: &bxcan::Frame) -> Option<protocol::Frame> {
        let bxcan::Id::Standard(id) = f.id() else { return None };
        let data = f.data()?;
        let mut d = [0u8; 8];
        for (o, i) in d.iter_mut().zip(data.iter()) {
            *o = *i;
        }
        Some(protocol::Frame { id: id.as_raw(), len: data.len() as u8, data: d })
    }

    pub struct Iwdg(IndependentWatchdog);
    impl Watchdog for Iwdg {
        fn feed(&mut self) {
            self.0.feed();
        }
    }

    /// DWT cycle counter at 168 MHz.
    pub struct Dwt;
    impl Clock for Dwt {
        fn now_us(&mut self) -> u32 {
            cortex_m::peripheral::DWT::cycle_count() / 168
        }
    }

    pub struct Stm32;
    impl Board for Stm32 {
        type Adc = AdcDma;
        type EStop = PE0<Input>;
        type Reset = PE1<Input>;
        type Key = PE2<Input>;
        type Lock = PE7<Input>;
        type Unlock = PE8<Input>;
        type ServoReady = PE3<Input>;
        type EndSwitch = PE4<Input>;
        type ServoEnable = PE5<Output<PushPull>>;
        type Lamp = PE6<Output<PushPull>>;
        type Pwm = PwmChannel<TIM3, 0>;
        type Feedback = Feedback;
        type Can = CanBus;
        type Watchdog = Iwdg;
        type Clock = Dwt;
    }

    static CONTROLLER: Mutex<RefCell<Option<Controller<Stm32>>>> = Mutex::new(RefCell::new(None));
    static TICK_TIMER: Mutex<RefCell<Option<CounterHz<TIM2>>>> = Mutex::new(RefCell::new(None));

    /// 500 kbit/s from APB1 = 42 MHz: prescaler 6, 1 + 11 + 2 = 14 tq, sample point 85.7 %.
    const CAN_BTR: u32 = (1 << 20) | (10 << 16) | 5;

    #[entry]
    fn main() -> ! {
        let (Some(dp), Some(mut cp)) = (pac::Peripherals::take(), cortex_m::Peripherals::take()) else {
            panic!("peripherals taken twice");
        };
        let rcc = dp.RCC.constrain();
        let clocks = rcc.cfgr.use_hse(8.MHz()).sysclk(168.MHz()).pclk1(42.MHz()).pclk2(84.MHz()).freeze();
        cp.DCB.enable_trace();
        cp.DWT.enable_cycle_counter();

        let gpioa = dp.GPIOA.split();
        let gpiob = dp.GPIOB.split();
        let gpioe = dp.GPIOE.split();

        // Levers and cylinder feedback on ADC1 through DMA2 stream 0.
        let adc_cfg = AdcConfig::default().dma(Dma::Continuous).scan(Scan::Enabled);
        let mut adc = Adc::adc1(dp.ADC1, true, adc_cfg);
        adc.configure_channel(&gpioa.pa0.into_analog(), Sequence::One, SampleTime::Cycles_144);
        adc.configure_channel(&gpioa.pa1.into_analog(), Sequence::Two, SampleTime::Cycles_144);
        adc.configure_channel(&gpioa.pa2.into_analog(), Sequence::Three, SampleTime::Cycles_144);
        adc.configure_channel(&gpioa.pa3.into_analog(), Sequence::Four, SampleTime::Cycles_144);
        let (Some(buf_a), Some(buf_b)) =
            (cortex_m::singleton!(: [u16; 4] = [0; 4]), cortex_m::singleton!(: [u16; 4] = [0; 4]))
        else {
            panic!("ADC buffers taken twice");
        };
        let dma = StreamsTuple::new(dp.DMA2);
        let dma_cfg = DmaConfig::default().memory_increment(true).double_buffer(false);
        let transfer = Transfer::init_peripheral_to_memory(dma.0, adc, buf_a, None, dma_cfg);
        let mut lever_adc = AdcDma { transfer, spare: Some(buf_b), last: [2048; 4] };
        lever_adc.transfer.start(|adc| adc.start_conversion());

        // Cylinder command: TIM3 CH1 on PA6, 20 kHz (RC-filtered to the servo's analog input).
        let pa6: PA6 = gpioa.pa6;
        let (_, (ch1, ..)) = dp.TIM3.pwm_hz(20.kHz(), &clocks);
        let mut pwm = ch1.with(pa6);
        pwm.enable();

        // CAN1 on PB8 (RX) / PB9 (TX), accept all standard frames.
        let can = {
            let mut c = bxcan::Can::builder(dp.CAN1.can((gpiob.pb9, gpiob.pb8)))
                .set_bit_timing(CAN_BTR)
                .set_automatic_retransmit(true)
                .enable();
            c.modify_filters().enable_bank(0, bxcan::Fifo::Fifo0, bxcan::filter::Mask32::accept_all());
            CanBus(c)
        };

        // Watchdog: 10 ticks without a completed tick resets the MCU (outputs go to their
        // reset state: enable low).
        let mut iwdg = IndependentWatchdog::new(dp.IWDG);
        iwdg.start(10.millis());

        let io = Io::<Stm32> {
            adc: lever_adc,
            estop: gpioe.pe0.into_pull_down_input(),
            reset: gpioe.pe1.into_pull_down_input(),
            key: gpioe.pe2.into_pull_down_input(),
            // Pulled down: a broken button wire never locks or unlocks.
            lock: gpioe.pe7.into_pull_down_input(),
            unlock: gpioe.pe8.into_pull_down_input(),
            servo_ready: gpioe.pe3.into_pull_down_input(),
            // Pulled up: a broken end-switch wire reads as "hit".
            end_switch: gpioe.pe4.into_pull_up_input(),
            servo_enable: gpioe.pe5.into_push_pull_output(),
            lamp: gpioe.pe6.into_push_pull_output(),
            pwm,
            feedback: Feedback,
            can,
            watchdog: Iwdg(iwdg),
            clock: Dwt,
        };
        let Ok(controller) = Controller::new(Config::default_crane(), io) else {
            panic!("invalid crane parameters");
        };
        defmt::info!("cab controller up");

        let mut timer = dp.TIM2.counter_hz(&clocks);
        if timer.start(1.kHz()).is_err() {
            panic!("TIM2 cannot run at 1 kHz");
        }
        timer.listen(Event::Update);
        cortex_m::interrupt::free(|cs| {
            CONTROLLER.borrow(cs).replace(Some(controller));
            TICK_TIMER.borrow(cs).replace(Some(timer));
        });
        // SAFETY: the handler only uses state moved into the mutexes above.
        unsafe { cortex_m::peripheral::NVIC::unmask(Interrupt::TIM2) };
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[interrupt]
    fn TIM2() {
        cortex_m::interrupt::free(|cs| {
            if let Some(t) = TICK_TIMER.borrow(cs).borrow_mut().as_mut() {
                let _ = t.wait();
            }
            if let Some(c) = CONTROLLER.borrow(cs).borrow_mut().as_mut() {
                c.tick();
            }
        });
    }
}
