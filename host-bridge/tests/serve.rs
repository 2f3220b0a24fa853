//! `host-bridge serve` refuses what it must before touching the bus or the network: an
//! address off loopback without a token, a token file that is not fit (empty, open to
//! others, a FIFO or a device), a missing interface. (Serving
//! a live bus needs SocketCAN: `tests/socketcan.rs` does it where vcan0 exists, as in the VM
//! test; the station itself is tested in the library and, through `sitl serve`, over a
//! real socket in hil-tests.)

use std::process::Command;

fn serve(args: &[&str]) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_host-bridge")).arg("serve").args(args).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn serve_refuses_an_open_address_without_a_token_and_a_missing_interface() {
    let (code, err) = serve(&["--can", "nosuchcan9", "--http", "0.0.0.0:0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a loopback address") && err.contains("--token-file"), "{err}");

    let dir = std::env::temp_dir().join(format!("hb-serve-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The token file is checked before anything else is touched: its kind, mode and content.
    let file = |name: &str, body: &str, mode: u32| {
        let p = dir.join(name);
        std::fs::write(&p, body).unwrap();
        std::fs::set_permissions(&p, std::os::unix::fs::PermissionsExt::from_mode(mode)).unwrap();
        p
    };
    let fifo = dir.join("fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    for (p, why) in [
        (file("blank", "\n", 0o600), "empty; expected one token"),
        (file("open", "0123456789abcdefghij\n", 0o644), "chmod 600"),
        (fifo, "is a FIFO"),
        ("/dev/zero".into(), "is a character device"),
    ] {
        let (code, err) =
            serve(&["--can", "nosuchcan9", "--http", "0.0.0.0:0", "--token-file", p.to_str().unwrap()]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("--token-file") && err.contains(why), "{}: {err}", p.display());
    }

    let (code, err) = serve(&["--can", "nosuchcan9", "--http", "127.0.0.1:0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("\"nosuchcan9\" does not exist") && err.contains("modprobe vcan"), "{err}");
    assert!(!err.contains("serving http://"), "nothing served for a missing bus: {err}");

    let (code, err) = serve(&["--can", "vcan0", "--http", "not-an-address"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--http"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
