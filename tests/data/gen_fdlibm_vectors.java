/*
 * Reference vectors for dablib_fmi/fdlibm.py, taken from java.lang.StrictMath,
 * whose sin, cos, asin, exp and log are specified to be bit-identical to fdlibm 5.3.
 *
 * Regenerate (JDK >= 11, single-file source launch; run from the repository root):
 *
 *     java tests/data/gen_fdlibm_vectors.java > tests/data/fdlibm_vectors.csv
 *
 * Output columns: func,x_hex,y_hex  (raw IEEE-754 bits, 16 lower-case hex digits).
 * The argument set is deterministic (java.util.Random with fixed seeds is specified
 * bit-for-bit by the Java platform).
 */

import java.util.ArrayList;
import java.util.List;
import java.util.Random;
import java.util.function.BiConsumer;
import java.util.function.DoubleSupplier;
import java.util.function.DoubleUnaryOperator;

public class gen_fdlibm_vectors {

    static final StringBuilder OUT = new StringBuilder();

    static void emit(String name, DoubleUnaryOperator f, List<Double> xs) {
        for (double x : xs) {
            double y = f.applyAsDouble(x);
            OUT.append(name).append(',')
               .append(String.format("%016x", Double.doubleToRawLongBits(x))).append(',')
               .append(String.format("%016x", Double.doubleToRawLongBits(y))).append('\n');
        }
    }

    static double bits(long b) { return Double.longBitsToDouble(b); }

    /** x, its two neighbours on each side, and the same for -x. */
    static void around(List<Double> l, double x) {
        double a = x;
        double b = x;
        l.add(x);
        l.add(-x);
        for (int i = 0; i < 2; i++) {
            a = Math.nextUp(a);
            b = Math.nextDown(b);
            l.add(a); l.add(b); l.add(-a); l.add(-b);
        }
    }

    static void specials(List<Double> l) {
        l.add(0.0); l.add(-0.0);
        l.add(Double.POSITIVE_INFINITY); l.add(Double.NEGATIVE_INFINITY);
        l.add(Double.NaN);
        l.add(Double.MIN_VALUE); l.add(-Double.MIN_VALUE);
        l.add(Double.MIN_NORMAL); l.add(-Double.MIN_NORMAL);
        l.add(bits(0x000fffffffffffffL)); l.add(1e-310); l.add(-1e-310);
        l.add(1e-300); l.add(-1e-300);
        l.add(Double.MAX_VALUE); l.add(-Double.MAX_VALUE);
        l.add(1.0); l.add(-1.0);
    }

    static double logUniform(Random r, double lo, double hi) {
        double e = Math.log(lo) + r.nextDouble() * (Math.log(hi) - Math.log(lo));
        return Math.exp(e);
    }

    /** n values of draw, in order (one call each). */
    static void draws(List<Double> l, int n, DoubleSupplier draw) {
        for (int i = 0; i < n; i++) l.add(draw.getAsDouble());
    }

    /** The arguments of one function: the specials, then those add puts in from a
     *  java.util.Random with the given seed. */
    static List<Double> args(long seed, BiConsumer<List<Double>, Random> add) {
        List<Double> l = new ArrayList<>();
        specials(l);
        add.accept(l, new Random(seed));
        return l;
    }

    static void sinArgs(List<Double> l, Random r) {
        double[] tiny = {0x1p-27, 0x1p-28, 1e-9, 1e-20};
        for (double t : tiny) around(l, t);
        // range boundaries of s_sin.c / e_rem_pio2.c / k_cos.c
        around(l, bits(0x3fe921fb54442d18L));  // pi/4
        around(l, bits(0x3fe921fb00000000L));
        around(l, bits(0x3fe921fc00000000L));
        around(l, bits(0x4002d97c00000000L));  // ~3pi/4
        around(l, bits(0x413921fb00000000L));  // ~2^19 pi/2
        around(l, bits(0x413921fc00000000L));
        around(l, 0x1p19 * Math.PI / 2);
        around(l, 0.3); around(l, 0.78125);
        // near multiples of pi/2 (all reduction iterations)
        for (int k = 1; k <= 40; k++) around(l, k * (Math.PI / 2));
        long[] ks = {100, 355, 1000, 6381, 52174, 100000, 260000, 524287, 524288,
                     1000000, 3000000, 33000000, 1L << 30, 1L << 40, 1L << 52};
        for (long k : ks) around(l, k * (Math.PI / 2));
        // known hard cases for argument reduction
        around(l, 6381956970095103.0 * Math.scalb(1.0, 797));
        around(l, 5.319372648326541e255);
        around(l, 1.0e22); around(l, 1.0e9); around(l, 1.0e300);
        around(l, 0x1p1023); around(l, 0x1p24); around(l, 0x1p53);
        for (int e = 20; e <= 1023; e += 7) l.add(Math.scalb(1.0 + r.nextDouble(), e));
        // random: |x| <= 1e6
        draws(l, 300, () -> (2 * r.nextDouble() - 1) * 1e6);
        // random: [0, 2^19 pi/2] (medium path) and small
        draws(l, 500, () -> r.nextDouble() * 823550.0);
        draws(l, 100, () -> (2 * r.nextDouble() - 1) * 4.0);
        draws(l, 100, () -> (r.nextBoolean() ? 1 : -1) * logUniform(r, 1e-12, 1e6));
        // DAMADICS use: sin(314.15926535897933*t)
        draws(l, 400, () -> 314.15926535897933 * (2621 + r.nextDouble() * (90000 - 2621)));
        for (long k = 1048476; k < 1048676; k++) l.add(314.15926535897933 * (k * 0.0025));
        for (long k = 34199900; k < 34200100; k++) l.add(314.15926535897933 * (k * 0.0025));
    }

    static void asinArgs(List<Double> l, Random r) {
        around(l, 1.0); around(l, 0.5); around(l, 0.975);
        around(l, bits(0x3fef333300000000L)); around(l, bits(0x3fe0000000000000L));
        around(l, 0x1p-27); around(l, 0x1p-26);
        l.add(1.0000001); l.add(-1.0000001); l.add(2.0); l.add(-2.0); l.add(1e300);
        draws(l, 1000, () -> 2 * r.nextDouble() - 1);
        draws(l, 400, () -> r.nextDouble() - 0.5);
        draws(l, 300, () -> (r.nextBoolean() ? 1 : -1) * (1 - logUniform(r, 1e-17, 0.5)));
        draws(l, 200, () -> (r.nextBoolean() ? 1 : -1) * logUniform(r, 1e-320, 0.5));
    }

    static void expArgs(List<Double> l, Random r) {
        around(l, bits(0x40862E42FEFA39EFL));  // o_threshold
        around(l, bits(0xc0874910D52D3051L));  // u_threshold
        around(l, bits(0x40862E4200000000L));
        around(l, bits(0x3fd62e4200000000L)); around(l, bits(0x3fd62e4300000000L));
        around(l, bits(0x3FF0A2B200000000L)); around(l, bits(0x3e30000000000000L));
        around(l, 0.5 * Math.log(2)); around(l, 1.5 * Math.log(2)); around(l, Math.log(2));
        around(l, -708.0); around(l, -708.4); around(l, -708.5); around(l, -709.0);
        around(l, -720.0); around(l, -740.0); around(l, -745.0); around(l, 709.0);
        draws(l, 1000, () -> -745.2 + r.nextDouble() * (710 + 745.2));
        draws(l, 400, () -> 2 * r.nextDouble() - 1);
        draws(l, 200, () -> -709.1 - r.nextDouble() * 36.2);  // subnormal results
        draws(l, 200, () -> (r.nextBoolean() ? 1 : -1) * logUniform(r, 1e-20, 700));
    }

    static void logArgs(List<Double> l, Random r) {
        l.add(-1.0); l.add(-2.5); l.add(-1e300); l.add(2.0); l.add(0.5); l.add(Math.E);
        around(l, 1.0); around(l, Math.sqrt(2)); around(l, Math.sqrt(0.5));
        around(l, 1 + 0x1p-20); around(l, 1 - 0x1p-20); around(l, 1 + 0x1p-21);
        around(l, bits(0x3ff6147a00000000L)); around(l, bits(0x3ff6b85100000000L));
        for (int e = -1074; e <= 1023; e += 9) l.add(Math.scalb(1.0, e));
        for (int e = -1074; e <= 1023; e += 11) l.add(Math.scalb(1.0 + 0x1p-30 * r.nextDouble(), e));
        draws(l, 800, () -> logUniform(r, 1e-300, 1e300));
        draws(l, 300, () -> 1 + (2 * r.nextDouble() - 1) * logUniform(r, 1e-16, 0.5));
        draws(l, 300, () -> r.nextDouble() * 4);
        draws(l, 150, () -> bits(1 + (long) (r.nextDouble() * 0x000fffffffffffffL)));  // subnormal
        draws(l, 100, () -> -logUniform(r, 1e-300, 1e300));
    }

    public static void main(String[] args) {
        List<Double> s = args(20240601L, gen_fdlibm_vectors::sinArgs);
        emit("sin", StrictMath::sin, s);
        emit("cos", StrictMath::cos, s);
        emit("asin", StrictMath::asin, args(20240602L, gen_fdlibm_vectors::asinArgs));
        emit("exp", StrictMath::exp, args(20240603L, gen_fdlibm_vectors::expArgs));
        emit("log", StrictMath::log, args(20240604L, gen_fdlibm_vectors::logArgs));
        System.out.print("func,x_hex,y_hex\n");
        System.out.print(OUT);
    }
}
