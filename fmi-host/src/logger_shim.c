/* The FMI 2.0 logger of the FMU host (fmi-host/src/instance.rs). The logger is C-variadic: this
 * function formats the message with vsnprintf and hands the text to the Rust sink that the component
 * environment points to (its first member is the sink's function). */
#include <stdarg.h>
#include <stdio.h>

typedef void (*tspvc_log_sink_fn)(void *sink, const char *instance, int status, const char *category,
                                  const char *text);

typedef struct {
    tspvc_log_sink_fn fn;
} tspvc_log_sink;

void tspvc_fmi2_logger(void *env, const char *instance, int status, const char *category,
                       const char *message, ...) {
    char text[8192];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message ? message : "(null)", ap);
    va_end(ap);
    if (env) {
        ((tspvc_log_sink *)env)->fn(env, instance, status, category, text);
    }
}
