use super::*;
use crate::bridge::{flags, Mirror};
use crate::instructor::SettingError;
use protocol::{alarm, fault, CanMessage, InstructorCmd, RxGuard};

fn station(levers: bool) -> Arc<Station> {
    Station::new(StationConfig { cab: "cab1".into(), levers, ..Default::default() })
}

const HTTP: Source = Source::Http;

#[test]
fn commands_become_sealed_instructor_frames_the_cab_accepts() {
    let st = station(false);
    let mut guard = RxGuard::for_msg::<InstructorCmd>();
    let mut last = None;
    for body in [
        &br#"{"wind":{"mean":12,"dir_deg":90,"gust":0.1}}"#[..],
        br#"{"freeze":true}"#,
        br#"{"inject":["estop","host-loss"]}"#,
        br#"{"reset":true}"#,
        br#"{"assists":["sway","soft-landing"]}"#,
    ] {
        st.command_json(body, HTTP).unwrap();
        let f = st.take_frames();
        assert!(!f.is_empty(), "{}", String::from_utf8_lossy(body));
        for f in f {
            assert_eq!(guard.check(&f), Ok(()), "CRC and counter");
            last = Some(InstructorCmd::decode(&f).unwrap());
        }
        assert!(st.take_frames().is_empty(), "taken once");
    }
    let c = last.unwrap();
    assert!(c.freeze && !c.reset);
    assert!((c.wind_mean - 12.0).abs() < 0.05 && (c.gust - 0.1).abs() < 0.01);
    assert!((c.wind_dir - std::f32::consts::FRAC_PI_2).abs() < 0.002);
    assert_eq!(c.fault_inject, protocol::inject::ESTOP | protocol::inject::HOST_LOSS);
    assert_eq!(protocol::assist_flags(c.assists), [true, false, true]);
    for f in st.periodic_frame() {
        assert_eq!(guard.check(&f), Ok(()), "the periodic frame continues the counter");
    }
}

#[test]
fn any_number_of_commands_between_two_takes_is_one_set_of_frames() {
    let st = station(false);
    for k in 0..1000 {
        st.command_json(format!(r#"{{"wind":{{"mean":{}}}}}"#, f64::from(k % 40)).as_bytes(), HTTP).unwrap();
    }
    st.command_json(br#"{"reset":true}"#, HTTP).unwrap();
    st.command_json(br#"{"freeze":true}"#, HTTP).unwrap();
    let f = st.take_frames();
    assert_eq!(f.len(), 2, "the reset's edge and the newest settings, not a frame per command");
    let (a, b) = (InstructorCmd::decode(&f[0]).unwrap(), InstructorCmd::decode(&f[1]).unwrap());
    assert!(a.reset && !b.reset && b.freeze && (b.wind_mean - 39.0).abs() < 0.05, "{a:?} {b:?}");
}

#[test]
fn bad_commands_are_refused_with_the_reason_and_change_nothing() {
    let st = station(false);
    type Is = fn(&CommandError) -> bool;
    let cases: [(&[u8], Is); 11] = [
        (br#"{"wind":{"mean":80}}"#, |e| matches!(e, CommandError::Setting(SettingError::Range { .. }))),
        (
            br#"{"inject":["bogus"]}"#,
            |e| matches!(e, CommandError::Setting(SettingError::UnknownFault(n)) if n == "bogus"),
        ),
        (br#"{"freez":true}"#, |e| matches!(e, CommandError::NotJson(_))),
        (br#"{}"#, |e| matches!(e, CommandError::Empty)),
        (br#"not json"#, |e| matches!(e, CommandError::NotJson(_))),
        (br#"{"levers":{"trolley":0.5}}"#, |e| matches!(e, CommandError::NoLevers)),
        (
            br#"{"cab":"cab9","freeze":true}"#,
            |e| matches!(e, CommandError::OtherCab { asked, .. } if asked == "cab9"),
        ),
        (br#"{"wind":{"dir_deg":1000}}"#, |e| matches!(e, CommandError::WindDirection(d) if *d == 1000.0)),
        (br#"{"assists":["autopilot"]}"#, |e| {
            matches!(e, CommandError::Setting(SettingError::UnknownAssist(_)))
        }),
        (br#"{"scenario":200}"#, |e| matches!(e, CommandError::Setting(SettingError::Scenario(200)))),
        (br#"{"clear":true,"freeze":true}"#, |e| matches!(e, CommandError::ClearIsSequence)),
    ];
    for (body, is) in cases {
        let e = st.command_json(body, HTTP).unwrap_err();
        assert!(is(&e), "{}: {e:?}", String::from_utf8_lossy(body));
    }
    assert!(st.take_frames().is_empty(), "nothing reached the cab");
    assert_eq!(st.settings(), Settings::default());
    let st = station(true);
    assert!(matches!(
        st.command_json(br#"{"levers":{"trolley":1.5}}"#, HTTP),
        Err(CommandError::Lever { name: "trolley", value: 1.5 })
    ));
    st.command_json(br#"{"levers":{"trolley":0.5,"lock":true}}"#, HTTP).unwrap();
    assert_eq!(st.take_levers(), Some(Levers { trolley: 0.5, lock: true, ..Default::default() }));
    assert_eq!(st.take_levers(), None, "taken once");
}

#[test]
fn a_second_page_never_moves_a_held_lever() {
    let st = station(true);
    let (p1, p2) = (st.client_connected(), st.client_connected());
    let l = |t: f32| CommandMsg {
        levers: Some(Levers { trolley: t, ..Default::default() }),
        ..Default::default()
    };
    st.command(&l(0.5), Source::Page(p1)).unwrap();
    let held = DriverError::ViewOnly(Holder::Page { client: p1 });
    assert!(matches!(st.command(&l(0.0), Source::Page(p2)), Err(CommandError::Driver(e)) if e == held));
    assert!(matches!(st.command(&l(0.0), HTTP), Err(CommandError::Driver(e)) if e == held));
    assert_eq!(st.take_levers().map(|l| l.trolley), Some(0.5), "page 2 changed nothing");
    // Handed over: the levers go to zero first, then page 2 drives.
    st.drive(p2, true).unwrap();
    assert_eq!(st.take_levers(), Some(Levers::default()));
    assert!(matches!(
        st.command(&l(0.5), Source::Page(p1)),
        Err(CommandError::Driver(DriverError::ViewOnly(_)))
    ));
    st.command(&l(-0.5), Source::Page(p2)).unwrap();
    // Its page closes: zero, free.
    st.client_gone(p2);
    assert_eq!(st.take_levers(), Some(Levers::default()));
    st.command(&l(0.2), HTTP).unwrap();
}

/// Runs that accept the name "ok.toml" only and record what they started.
struct Fake(Arc<Mutex<Vec<RunChoice>>>);
impl Runs for Fake {
    fn list(&self) -> RunList {
        RunList { choosable: true, scenarios: vec!["ok.toml".into()], ..Default::default() }
    }
    fn start(&self, c: &RunChoice) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        match c {
            RunChoice::Scenario(n) if n != "ok.toml" => Err(format!("no scenario {n:?}").into()),
            _ => {
                lock(&self.0).push(c.clone());
                Ok(())
            }
        }
    }
}

fn run(title: &str) -> RunInfo {
    RunInfo { title: title.into(), ..Default::default() }
}

#[test]
fn a_run_choice_needs_runs_and_goes_alone_and_a_new_run_starts_afresh() {
    let st = station(false);
    let e = st.command_json(br#"{"run":{"scenario":"a.toml"}}"#, HTTP).unwrap_err();
    assert!(matches!(e, CommandError::NoRunFiles), "{e:?}");
    assert!(!st.runs().choosable);
    assert!(st.take_frames().is_empty(), "nothing reached the cab");

    let started = Arc::new(Mutex::new(Vec::new()));
    let cfg = StationConfig { cab: "c".into(), levers: true, run: run("first"), ..Default::default() };
    let st = Station::with_runs(cfg, Some(Box::new(Fake(started.clone()))));
    assert!(st.runs().choosable);
    st.command_json(br#"{"run":{"scenario":"ok.toml"}}"#, HTTP).unwrap();
    st.command_json(br#"{"run":"default"}"#, HTTP).unwrap();
    type Is = fn(&CommandError) -> bool;
    let cases: [(&[u8], Is); 3] = [
        (
            br#"{"run":{"scenario":"no.toml"}}"#,
            |e| matches!(e, CommandError::Run(why) if why.to_string() == r#"no scenario "no.toml""#),
        ),
        (br#"{"run":"default","freeze":true}"#, |e| matches!(e, CommandError::RunNotAlone)),
        (br#"{"run":{"file":"x"}}"#, |e| matches!(e, CommandError::NotJson(_))),
    ];
    for (body, is) in cases {
        let e = st.command_json(body, HTTP).unwrap_err();
        assert!(is(&e), "{}: {e:?}", String::from_utf8_lossy(body));
    }
    assert_eq!(*lock(&started), [RunChoice::Scenario("ok.toml".into()), RunChoice::Default]);

    // The cab's side restarts: settings, scores and the title start afresh; the old
    // debrief stays.
    st.command_json(br#"{"freeze":true,"wind":{"mean":10}}"#, HTTP).unwrap();
    st.publish_score(1.0, &MoveScore::default());
    let (_, mut pages) = st.subscribe();
    let _ = pages.try_recv();
    st.begin_run(RunInfo { choice: Some(RunChoice::Default), ..run("second") });
    assert_eq!(st.settings(), Settings { counter: st.settings().counter, ..Settings::default() });
    assert!(st.take_frames().is_empty(), "the old run's command is not sent to the new cab");
    assert_eq!(st.scores_json(), "[]");
    assert!(st.state_json().is_none());
    assert_eq!(st.title(), "second");
    assert!(st.report_html(None).unwrap().contains("second"));
    let old = st.report_html(Some(1)).unwrap();
    assert!(old.contains("first") && old.contains("freeze on"), "{old}");
    let m: serde_json::Value = serde_json::from_str(&pages.try_recv().unwrap()).unwrap();
    assert_eq!(
        (m["type"].as_str(), m["title"].as_str(), m["n"].as_u64()),
        (Some("run"), Some("second"), Some(2))
    );
    assert_eq!(m["choice"], "default");
}

#[test]
fn state_json_has_the_datagram_fields_names_and_the_cabs_echo() {
    let st = station(false);
    let v = VisualState {
        time: 3.5,
        trolley_x: 12.0,
        flags: flags::FROZEN | flags::HOST_OK,
        faults: fault::ESTOP,
        alarms: alarm::WIND,
        mode: 4,
        ..Default::default()
    };
    let mut m = Mirror::new();
    let cmd = InstructorCmd {
        wind_mean: 15.0,
        wind_dir: std::f32::consts::PI,
        fault_inject: protocol::inject::ESTOP,
        scenario: 3,
        assists: protocol::assist_bits([true, false, false]),
        ..Default::default()
    };
    let _ = m.on_frame(0.0, &protocol::TxCounter::new().encode(&cmd));
    st.publish_state(v, CabEcho::of(&m), CabExtras::default());
    let j: serde_json::Value = serde_json::from_str(&st.state_json().unwrap()).unwrap();
    let datagram: serde_json::Value = serde_json::from_str(&v.to_json()).unwrap();
    for (k, val) in datagram.as_object().unwrap() {
        assert_eq!(&j[k], val, "{k}");
    }
    assert_eq!(j["cab"], "cab1");
    assert_eq!(j["t"], 3.5);
    assert_eq!(j["frozen"], true);
    assert_eq!(j["mode_name"], "EStop");
    assert_eq!(j["fault_names"], serde_json::json!(["estop"]));
    assert_eq!(j["alarm_names"], serde_json::json!(["wind"]));
    let i = &j["instructor"];
    assert_eq!(
        (i["inject"].clone(), i["scenario"].clone()),
        (serde_json::json!(["estop"]), serde_json::json!(3))
    );
    assert_eq!(i["assists"], serde_json::json!(["sway"]));
    assert!(
        (i["wind_mean"].as_f64().unwrap() - 15.0).abs() < 0.05
            && (i["wind_dir_deg"].as_f64().unwrap() - 180.0).abs() < 0.2
    );
    assert!(j["inputs"].is_null() && j["spreader"].is_null(), "none before their frames");
    let r = st.report_html(None).unwrap();
    assert!(r.contains("estop") && r.contains("<svg"), "the report lists the fault met");
}

#[test]
fn the_bay_follows_the_twistlocks_and_pages_hear_of_it() {
    let bay = scene::test_bay();
    let st =
        Station::new(StationConfig { run: RunInfo { bay: Some(bay), ..run("r") }, ..Default::default() });
    let (_, mut pages) = st.subscribe();
    let mut m = Mirror::new();
    m.spreader = Some(protocol::SpreaderState { locked: true, landed: true, ..Default::default() });
    let v = VisualState { payload_x: 45.0, payload_y: 50.0, payload_z: 13.2, ..Default::default() };
    st.publish_state(v, CabEcho::of(&m), CabExtras::default());
    let msg: serde_json::Value = serde_json::from_str(&pages.try_recv().unwrap()).unwrap();
    assert_eq!(msg["type"], "bay");
    let boxes = msg["bay"]["supports"].as_array().unwrap().iter().filter(|s| s["container"] == true).count();
    assert_eq!(boxes, 0, "the box is on the spreader now: {msg}");
    assert_eq!(msg["bay"]["loaded"], true);
    assert_eq!(st.run_info().bay.unwrap().supports.len(), 2, "ground and hatch stay");
}

#[test]
fn a_mode_is_named_as_the_dbc_names_it_and_a_value_it_does_not_define_is_unknown() {
    use super::msg::mode_name;
    let named: Vec<_> = (0..8).map(mode_name).collect();
    assert_eq!(
        named,
        ["PowerOn", "WaitLeversZero", "Ready", "Running", "EStop", "Fault", "unknown", "unknown"]
    );
    assert_eq!(mode_name(255), "unknown");
}

#[test]
fn session_messages_are_numbered_so_a_page_keeps_the_newest() {
    let st = station(false);
    let a = st.session_msg()["seq"].as_u64().unwrap();
    st.report_recording(Default::default());
    let b = st.session_msg()["seq"].as_u64().unwrap();
    assert!(b > a, "{a} then {b}");
}

#[test]
fn a_score_message_is_flat_with_its_figures_in_the_pages_order() {
    let st = station(false);
    let s = MoveScore {
        cycle_time: 41.5,
        max_swing: 0.25,
        residual_swing: 0.125,
        landing_speed: 0.5,
        hard_landing: true,
        align_error: 0.0625,
        attempts: 2,
        collisions: 1,
        kind: protocol::MoveKind::Place,
        ..Default::default()
    };
    st.publish_score(3.0, &s);
    assert_eq!(
        st.scores_json(),
        r#"[{"type":"score","cab":"cab1","n":1,"t":3.0,"mv":"place","cycle_time":41.5,"max_swing":0.25,"residual_swing":0.125,"landing_speed":0.5,"hard_landing":true,"align_error":0.0625,"attempts":2,"collisions":1}]"#
    );
}
