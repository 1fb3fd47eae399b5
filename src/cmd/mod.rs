//! One module per subcommand. Each has `Args` (clap) and `run(Args) -> ExitCode`.
//! [`terminal`] is what they share on the terminal: progress and Ctrl-C.

pub mod terminal;

pub mod check;
pub mod info;
pub mod merge;
pub mod proxy;
pub mod render;
pub mod serve;
pub mod shade;
pub mod sim;
pub mod test_shaders;
