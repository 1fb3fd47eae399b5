//! The `nimbus` command line.
fn main() {
    println!("nimbus");
}
