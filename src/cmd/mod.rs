//! One module per subcommand. Each has `Args` (clap) and `run(Args) -> ExitCode`.

pub mod bench;
pub mod check;
pub mod example_fields;
pub mod info;
pub mod merge;
pub mod proxy;
pub mod render;
pub mod shade;
pub mod sim;
pub mod test_shaders;
