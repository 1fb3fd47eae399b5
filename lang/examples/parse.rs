use nimbus_lang::{FrontEndOptions, parse_file, report, span::SourceMap};
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let mut sm = SourceMap::new();
    let opts = FrontEndOptions::default();
    let (tu, diags) = parse_file(&mut sm, std::path::Path::new(&path), &opts);
    print!("{}", report::render(&diags, &sm, false));
    if std::env::args().nth(2).is_some() {
        println!("{:#?}", tu);
    } else {
        println!("ok={}", tu.is_some());
    }
}
