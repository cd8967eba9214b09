#include "alloc_counter.h"

#include <stddef.h>

#if TEST_COUNTS_ALLOCATIONS
extern void *__libc_malloc(size_t n);
extern void *__libc_calloc(size_t n, size_t size);
extern void *__libc_realloc(void *p, size_t n);

/* volatile: the wrappers may run from any library, and the test reads the count around calls the
 * compiler cannot see into. */
static volatile long count;

void *malloc(size_t n);
void *calloc(size_t n, size_t size);
void *realloc(void *p, size_t n);

void *malloc(size_t n)
{
    ++count;
    return __libc_malloc(n);
}

void *calloc(size_t n, size_t size)
{
    ++count;
    return __libc_calloc(n, size);
}

void *realloc(void *p, size_t n)
{
    ++count;
    return __libc_realloc(p, n);
}

long test_alloc_count(void)
{
    return count;
}
#else
long test_alloc_count(void)
{
    return 0;
}
#endif
