/* Track equations: profile lookup at distance speed * t; the CSV reader for profiles.
 *
 * The profile grammar is the one of models/profiles.py (module docstring); the
 * Python reader accepts and refuses the same files, naming the same line (tests/test_profile_grammar.py
 * feeds one corpus to both). In short: a regular file of at most 2^30 bytes without NUL bytes;
 * lines end in LF, a CR before it is dropped; line 1 is exactly distance,z_left,z_right; then rows
 * of three fields [+-](digits[.digits] | .digits)[(e|E)[+-]digits], finite (an underflow to a
 * subnormal or zero is a value), distances strictly increasing; at least two rows; blank lines
 * (spaces and tabs) only at the end.
 *
 * The loaded profile is the instance's model data (fmu_cache_new): FMU states share it and carry
 * it when serialized, so restoring a state never reads the file again. Layout: the row count n
 * (uint64), then n rows of (distance, z_left, z_right) doubles. */
#define _POSIX_C_SOURCE 200809L /* stat: refuse directories and FIFOs before opening them */
#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmu_core.h"

#define PROFILE_MAX_BYTES (1ul << 30)
static const char HEADER[] = "distance,z_left,z_right";

typedef struct {
    size_t n;
    const double *rows; /* 3 n doubles: distance, z_left, z_right */
} Profile;

static Profile profile_view(const void *data) {
    uint64_t n;
    memcpy(&n, data, sizeof(n));
    return (Profile){(size_t)n, (const double *)data + 1};
}

/* True when the whole field [s, end) is a number of the grammar. */
static bool is_number(const char *s, const char *end) {
    const char *c = s;
    if (c < end && (*c == '+' || *c == '-')) c++;
    const char *digits = c;
    while (c < end && *c >= '0' && *c <= '9') c++;
    size_t mantissa = (size_t)(c - digits);
    if (c < end && *c == '.') {
        c++;
        const char *fraction = c;
        while (c < end && *c >= '0' && *c <= '9') c++;
        mantissa += (size_t)(c - fraction);
    }
    if (mantissa == 0) return false;
    if (c < end && (*c == 'e' || *c == 'E')) {
        c++;
        if (c < end && (*c == '+' || *c == '-')) c++;
        const char *exponent = c;
        while (c < end && *c >= '0' && *c <= '9') c++;
        if (c == exponent) return false;
    }
    return c == end;
}

/* Value of a field that is_number accepted: strtod, correctly rounded, whatever the host's
 * locale (the decimal point is swapped for the locale's when it is not '.'). */
static bool field_value(const char *s, const char *end, double *value) {
    const char *point = localeconv()->decimal_point;
    const size_t n = (size_t)(end - s);
    char local[128];
    char *copy = local;
    const char *text = s; /* s is followed by ',', CR, LF or the buffer's terminating NUL */
    if (point && strcmp(point, ".") != 0) {
        if (strlen(point) != 1) return false;
        if (n + 1 > sizeof(local) && !(copy = malloc(n + 1))) return false;
        for (size_t i = 0; i < n; i++) copy[i] = s[i] == '.' ? point[0] : s[i];
        copy[n] = '\0';
        text = copy;
    }
    char *stop;
    *value = strtod(text, &stop);
    const bool whole = stop == text + n;
    if (copy != local) free(copy);
    return whole && isfinite(*value); /* ERANGE on underflow is fine: the result is the value */
}

static const char *const COLUMNS[3] = {"distance", "z_left", "z_right"};

typedef struct {
    double *rows;
    size_t n, capacity; /* in rows */
} Rows;

static bool append_row(Rows *r, const double row[3]) {
    if (r->n == r->capacity) {
        const size_t capacity = r->capacity ? 2 * r->capacity : 1024;
        double *grown = capacity < SIZE_MAX / (3 * sizeof(double)) ? realloc(r->rows, capacity * 3 * sizeof(double)) : NULL;
        if (!grown) return false;
        r->rows = grown;
        r->capacity = capacity;
    }
    memcpy(r->rows + 3 * r->n, row, 3 * sizeof(double));
    r->n++;
    return true;
}

/* Parse the file's bytes [text, text + size) (text[size] == '\0'); on failure the line (0: none)
 * and the reason. */
static bool parse_profile(const char *text, size_t size, Rows *rows, int *line, char *reason, size_t reason_size) {
    const char *cursor = text, *const stop = text + size;
    int blank_at = 0;
    *line = 0;
    if (size == 0) {
        *line = 1;
        snprintf(reason, reason_size, "the file is empty; the first line must be %s", HEADER);
        return false;
    }
    while (cursor < stop) {
        const char *eol = memchr(cursor, '\n', (size_t)(stop - cursor));
        const char *end = eol ? eol : stop;
        const char *next = eol ? eol + 1 : stop;
        if (end > cursor && end[-1] == '\r') end--;
        ++*line;
        if (memchr(cursor, '\0', (size_t)(end - cursor))) {
            snprintf(reason, reason_size, "contains a NUL byte");
            return false;
        }
        const size_t length = (size_t)(end - cursor);
        if (*line == 1) {
            if (length >= 3 && memcmp(cursor, "\xEF\xBB\xBF", 3) == 0) {
                snprintf(reason, reason_size, "starts with a byte-order mark; save it as UTF-8 without BOM");
                return false;
            }
            if (length != strlen(HEADER) || memcmp(cursor, HEADER, length) != 0) {
                snprintf(reason, reason_size, "the header must be exactly %s", HEADER);
                return false;
            }
        } else if (strspn(cursor, " \t") >= length) {
            if (!blank_at) blank_at = *line;
        } else if (blank_at) {
            *line = blank_at;
            snprintf(reason, reason_size, "blank lines are only allowed at the end");
            return false;
        } else {
            const char *c1 = memchr(cursor, ',', length);
            const char *c2 = c1 ? memchr(c1 + 1, ',', (size_t)(end - c1 - 1)) : NULL;
            if (!c2 || memchr(c2 + 1, ',', (size_t)(end - c2 - 1))) {
                snprintf(reason, reason_size, "expected three comma-separated numbers");
                return false;
            }
            const char *const from[3] = {cursor, c1 + 1, c2 + 1}, *const to[3] = {c1, c2, end};
            double row[3];
            for (int i = 0; i < 3; i++) {
                if (!is_number(from[i], to[i]) || !field_value(from[i], to[i], &row[i])) {
                    const int shown = to[i] - from[i] > 40 ? 40 : (int)(to[i] - from[i]);
                    snprintf(reason, reason_size, "%s = '%.*s' is not a finite decimal number", COLUMNS[i], shown,
                             from[i]);
                    return false;
                }
            }
            if (rows->n > 0 && !(row[0] > rows->rows[3 * (rows->n - 1)])) {
                snprintf(reason, reason_size, "distance %.17g does not increase (previous %.17g)", row[0],
                         rows->rows[3 * (rows->n - 1)]);
                return false;
            }
            if (!append_row(rows, row)) {
                snprintf(reason, reason_size, "out of memory");
                return false;
            }
        }
        cursor = next;
    }
    if (rows->n < 2) {
        snprintf(reason, reason_size, "%zu data rows; at least two rows are needed", rows->n);
        return false;
    }
    return true;
}

/* The file's bytes (NUL-terminated; *size without it), at most PROFILE_MAX_BYTES + 1 of them and
 * none after the first NUL byte's read block (the file is refused at or before that line); NULL
 * after logging why. */
static char *read_file(const Instance *inst, const char *path, size_t *size) {
    struct stat info;
    if (stat(path, &info) != 0) {
        fmu_error(inst, "profile %s: cannot open: %s", path, strerror(errno));
        return NULL;
    }
    if (!S_ISREG(info.st_mode)) {
        fmu_error(inst, "profile %s: cannot read: not a regular file%s", path,
                  S_ISDIR(info.st_mode) ? " (it is a directory)" : "");
        return NULL;
    }
    if ((unsigned long long)info.st_size > PROFILE_MAX_BYTES) {
        fmu_error(inst, "profile %s: %lld bytes; a profile has at most %lu", path, (long long)info.st_size,
                  PROFILE_MAX_BYTES);
        return NULL;
    }
    FILE *f = fopen(path, "rb");
    if (!f) {
        fmu_error(inst, "profile %s: cannot open: %s", path, strerror(errno));
        return NULL;
    }
    enum { BLOCK = 1 << 16 };
    char *text = NULL;
    size_t n = 0;
    bool nul = false;
    while (!nul && n <= PROFILE_MAX_BYTES) {
        char *grown = realloc(text, n + BLOCK + 1);
        if (!grown) {
            fmu_error(inst, "profile %s: out of memory", path);
            free(text);
            fclose(f);
            return NULL;
        }
        text = grown;
        const size_t got = fread(text + n, 1, BLOCK, f);
        nul = memchr(text + n, '\0', got) != NULL;
        n += got;
        if (got < BLOCK) break;
    }
    const bool failed = ferror(f) != 0;
    const int error = errno;
    fclose(f);
    if (failed) {
        fmu_error(inst, "profile %s: cannot read: %s", path, strerror(error));
        free(text);
        return NULL;
    }
    if (!nul && n > PROFILE_MAX_BYTES) { /* it grew since stat */
        fmu_error(inst, "profile %s: more than %lu bytes; a profile has at most %lu", path, PROFILE_MAX_BYTES,
                  PROFILE_MAX_BYTES);
        free(text);
        return NULL;
    }
    text[n] = '\0';
    *size = n;
    return text;
}

/* Read a profile CSV into the instance's model data; on failure log "<file>: line N: reason". */
static FmuStatus read_profile(Instance *inst, const char *path) {
    size_t size;
    char *text = read_file(inst, path, &size);
    if (!text) return FMU_ERROR;
    Rows rows = {NULL, 0, 0};
    int line;
    char reason[160];
    const bool ok = parse_profile(text, size, &rows, &line, reason, sizeof(reason));
    free(text);
    if (!ok) {
        fmu_error(inst, "profile %s: line %d: %s", path, line, reason);
        free(rows.rows);
        return FMU_ERROR;
    }
    double *data = fmu_cache_new(inst, sizeof(double) * (1 + 3 * rows.n));
    if (data) {
        const uint64_t n = rows.n;
        memcpy(data, &n, sizeof(n));
        memcpy(data + 1, rows.rows, 3 * rows.n * sizeof(double));
    }
    free(rows.rows);
    return data ? FMU_OK : FMU_ERROR;
}

/* Initialisation: (re)load the profile the parameters name. */
static FmuStatus load(Instance *inst) {
    const ModelVariables *v = &inst->d.v;
    FmuStatus status;
    if (v->track == 0) {
        if (v->profile[0] == '\0') {
            fmu_error(inst, "track = 0 needs a CSV file in profile");
            return FMU_ERROR;
        }
        status = read_profile(inst, v->profile);
    } else if (v->track < 0 || v->track > MODEL_N_RESOURCES) {
        fmu_error(inst, "track = %d names no built-in profile", (int)v->track);
        return FMU_ERROR;
    } else {
        /* track k is the k-th resource of the table (variables.toml) */
        char *path = fmu_resource_path(inst, model_resource_names[v->track - 1]);
        if (!path) return FMU_ERROR;
        status = read_profile(inst, path);
        free(path);
    }
    if (status != FMU_OK) return FMU_ERROR;
    const Profile p = profile_view(fmu_cache_data(inst, NULL));
    fmu_event(inst, "profile loaded: %zu rows, %g m to %g m", p.n, p.rows[0], p.rows[3 * (p.n - 1)]);
    inst->d.s.lap = 0;
    return FMU_OK;
}

/* Elevations at distance d (linear interpolation; wrapped with repeat, clamped otherwise). */
static void elevation(const Instance *inst, const Profile *p, double d, double *z_left, double *z_right) {
    const double *r = p->rows;
    const size_t last_row = p->n - 1;
    const double first = r[0], last = r[3 * last_row];
    if (inst->d.v.repeat) {
        const double period = last - first;
        d = first + fmod(d - first, period);
        if (d < first) d += period;
    }
    if (d <= first) {
        *z_left = r[1];
        *z_right = r[2];
        return;
    }
    if (d >= last) {
        *z_left = r[3 * last_row + 1];
        *z_right = r[3 * last_row + 2];
        return;
    }
    size_t lo = 0, hi = last_row; /* distance[lo] <= d < distance[hi] */
    while (hi - lo > 1) {
        const size_t mid = (lo + hi) / 2;
        if (r[3 * mid] <= d) lo = mid; else hi = mid;
    }
    const double *a = r + 3 * lo, *b = r + 3 * hi;
    const double w = (d - a[0]) / (b[0] - a[0]);
    *z_left = a[1] + w * (b[1] - a[1]);
    *z_right = a[2] + w * (b[2] - a[2]);
}

static void outputs(Instance *inst) {
    ModelVariables *v = &inst->d.v;
    const void *data = fmu_cache_data(inst, NULL);
    if (!data) return; /* not reached: an initialized Track always has its profile */
    const Profile p = profile_view(data);
    const double d = v->speed * fmu_model_time(inst);
    v->distance = d;
    elevation(inst, &p, d, &v->z_fl, &v->z_fr);
    elevation(inst, &p, d - v->wheelbase, &v->z_rl, &v->z_rr);
}

/* A new lap of a repeated profile (event), or the end of a profile that is not repeated (warning). */
static FmuStatus end_step(Instance *inst) {
    const void *data = fmu_cache_data(inst, NULL);
    if (!data) return FMU_OK;
    const Profile p = profile_view(data);
    const ModelVariables *v = &inst->d.v;
    const double first = p.rows[0], end = p.rows[3 * (p.n - 1)], length = end - first;
    const double d = v->speed * fmu_model_time(inst); /* front axle */
    const double laps = floor((d - first) / length);
    if (!(laps > (double)inst->d.s.lap)) return FMU_OK;
    const bool first_end = inst->d.s.lap == 0;
    inst->d.s.lap = laps > 1e9 ? 1000000000 : (int32_t)laps;
    if (v->repeat) {
        fmu_event(inst, "t = %.6f s: the front axle starts lap %d of the %g m profile", inst->d.time,
                  (int)inst->d.s.lap + 1, length);
        return FMU_OK;
    }
    if (!first_end) return FMU_OK;
    fmu_warning(inst, "t = %.6f s: the front axle passed the end of the profile (%g m) and repeat = false: the "
                "elevations hold their last values", inst->d.time, end);
    return FMU_WARNING;
}

static bool check_state(const FmuSnapshot *d, char *why, size_t why_size) {
    if (d->s.lap < 0) {
        snprintf(why, why_size, "the lap count %d is negative", (int)d->s.lap);
        return false;
    }
    return true;
}

/* A serialized profile: the layout above, at least two rows, finite, distances increasing. */
static bool check_cache(const FmuSnapshot *d, const void *data, size_t size, char *why, size_t why_size) {
    (void)d;
    if (!data) {
        snprintf(why, why_size, "an initialized Track state carries no profile");
        return false;
    }
    uint64_t n = 0;
    if (size >= sizeof(n)) memcpy(&n, data, sizeof(n));
    if (size < sizeof(n) || n < 2 || n > (size - sizeof(n)) / (3 * sizeof(double)) ||
        size != sizeof(double) * (1 + 3 * (size_t)n)) {
        snprintf(why, why_size, "its profile of %zu bytes is not a row count and at least two rows", size);
        return false;
    }
    const Profile p = profile_view(data);
    for (size_t i = 0; i < 3 * p.n; i++) {
        if (!isfinite(p.rows[i])) {
            snprintf(why, why_size, "its profile holds %g in row %zu", p.rows[i], i / 3 + 1);
            return false;
        }
    }
    for (size_t i = 1; i < p.n; i++) {
        if (!(p.rows[3 * i] > p.rows[3 * (i - 1)])) {
            snprintf(why, why_size, "its profile's distances do not increase at row %zu", i + 1);
            return false;
        }
    }
    return true;
}

const ModelHooks model_hooks = {
    .initialize = load,
    .outputs = outputs,
    .end_step = end_step,
    .check_state = check_state,
    .check_cache = check_cache,
};
