/* Placeholder replaced by the CLI module. */
#include <stdio.h>
int main(void) { return 0; }
