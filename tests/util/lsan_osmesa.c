/* tinyq tests — LeakSanitizer suppression for Mesa (linked into every test binary).
 * libOSMesa keeps the framebuffers that OSMesaMakeCurrent creates in a library-global list and
 * never frees them (Mesa 22, src/gallium/frontends/osmesa/osmesa.c); bounded, one per format,
 * not a tinyq leak. LSan reads this hook at exit; in builds without sanitizers it is unused. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libOSMesa.so\n";
}
