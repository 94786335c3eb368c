//! `porefrac`: command-line entry point for long runs.

fn main() {
    println!("porefrac {}", hf::VERSION);
}
