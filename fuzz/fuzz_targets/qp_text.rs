//! libFuzzer entry point; the body is `qp_fuzz::qp_text` (it panics on a bug).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = qp_fuzz::qp_text(data);
});
