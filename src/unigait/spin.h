/* Shared by unigait's hand-written C libraries (assembly/batch.c, assembly/kernels.c,
   linsol/condensed.c): inlined into each source by unigait.codegen.c_source before it is hashed
   and compiled, so the cache key covers it. */
#ifndef UNIGAIT_SPIN_H
#define UNIGAIT_SPIN_H

/* a hint to the core that this is a spin-wait loop */
static inline void cpu_relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    __asm__ __volatile__("yield");
#endif
}

#endif
