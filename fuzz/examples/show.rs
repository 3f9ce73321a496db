//! Decode a fuzz input and run its body, printing the problem:
//! `cargo run -p qp-fuzz --example show -- qp_bytes|qp_text|walking FILE`
//! (or a hex string).

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        eprintln!("usage: show qp_bytes|qp_text|walking FILE|HEX");
        std::process::exit(2);
    }
    let data = std::fs::read(&args[2]).unwrap_or_else(|_| {
        (0..args[2].len() / 2)
            .map(|i| u8::from_str_radix(&args[2][2 * i..2 * i + 2], 16).expect("hex"))
            .collect()
    });
    match args[1].as_str() {
        "qp_bytes" => {
            println!("{:#?}", qp_fuzz::decode_qp_bytes(&data));
            qp_fuzz::qp_bytes(&data);
        }
        "qp_text" => {
            println!("{}", String::from_utf8_lossy(&data));
            qp_fuzz::qp_text(&data);
        }
        "walking" => {
            println!("{:#?}", qp_fuzz::walking::decode_walking(&data));
            println!("{:?}", qp_fuzz::walking::walking(&data));
        }
        other => panic!("unknown target {other}"),
    }
    println!("ok");
}
