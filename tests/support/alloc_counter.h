/*
 * alloc_counter: counts the test process's malloc, calloc and realloc calls, so a test can prove that a loop
 * allocates nothing after start-up (house rule: no allocation in the control loop).
 *
 * Linked into a test executable, alloc_counter.c replaces the C library's allocators with counting wrappers.
 * Under AddressSanitizer the sanitizer owns the allocators: nothing is replaced, TEST_COUNTS_ALLOCATIONS is
 * 0 and the count stays 0, so tests skip their allocation checks there (the normal build runs them).
 */
#ifndef TEST_ALLOC_COUNTER_H
#define TEST_ALLOC_COUNTER_H

#if defined(__SANITIZE_ADDRESS__)
#define TEST_COUNTS_ALLOCATIONS 0
#else
#define TEST_COUNTS_ALLOCATIONS 1
#endif

/* Allocator calls so far (cumulative, never reset). */
long test_alloc_count(void);

#endif
