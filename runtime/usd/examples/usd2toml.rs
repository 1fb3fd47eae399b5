//! Prints the scene document a stage translates to:
//! `cargo run -p nimbus-usd --example usd2toml -- shot.usda [frame]`.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let frame = args.get(2).and_then(|f| f.parse().ok());
    match nimbus_usd::translate(
        std::path::Path::new(&args[1]),
        nimbus_usd::Request { frame, resolution: None },
    ) {
        Ok(t) => {
            print!("{}", t.text);
            for w in t.warnings {
                eprintln!("warning: {w}");
            }
        }
        Err(e) => eprintln!("{e}"),
    }
}
