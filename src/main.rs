fn main() {
    std::process::exit(spoutlab::cli::main());
}
