fn main() {
    std::process::exit(centroidal::cli::main_entry());
}
