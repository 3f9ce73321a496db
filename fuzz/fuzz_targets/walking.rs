//! libFuzzer entry point; the body is `qp_fuzz::walking::walking` (it panics on a bug).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = qp_fuzz::walking::walking(data);
});
