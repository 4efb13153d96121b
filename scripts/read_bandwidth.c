/* How long two threads take to read a 1024² frame's primary hits (a million 24-byte
 * `Option<Hit>`, 24 MiB) that are no longer in cache: the floor under any pass over
 * `TraceResult::primary`, such as the shading's. Each round first writes 64 MiB elsewhere
 * (evicting the hits), then times the two threads reading half each; the best of eight
 * rounds is printed.
 *
 *     cc -O2 -pthread scripts/read_bandwidth.c -o target/read_bandwidth && target/read_bandwidth
 *
 * Quoted in docs/bench-log.md's twentieth session. */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define HITS (24u << 20)
#define EVICT (64u << 20)

static unsigned char *hits, *evict;

struct half { size_t from, to; unsigned long sum; };

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + t.tv_nsec * 1e-9;
}

static void *read_half(void *p) {
    struct half *h = p;
    unsigned long s = 0;
    for (size_t i = h->from; i < h->to; i += 8) s += *(const unsigned long *)(hits + i);
    h->sum = s;
    return 0;
}

int main(void) {
    hits = malloc(HITS);
    evict = malloc(EVICT);
    if (!hits || !evict) return 1;
    memset(hits, 1, HITS);
    double best = 1e9;
    unsigned long check = 0;
    for (int round = 0; round < 8; round++) {
        memset(evict, round, EVICT);
        struct half h[2] = {{0, HITS / 2, 0}, {HITS / 2, HITS, 0}};
        pthread_t t[2];
        double start = now();
        for (int i = 0; i < 2; i++) pthread_create(&t[i], 0, read_half, &h[i]);
        for (int i = 0; i < 2; i++) pthread_join(t[i], 0);
        double took = now() - start;
        if (took < best) best = took;
        check += h[0].sum + h[1].sum;
    }
    printf("24 MiB read by two threads, out of cache: %.2f ms (%.1f GB/s) [%lu]\n", best * 1e3,
           HITS / best / 1e9, check & 1);
    return 0;
}
