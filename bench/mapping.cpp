// bench/mapping: filled in by the mapping work (issue 4)
int main() { return 0; }
