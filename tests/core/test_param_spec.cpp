// The typed parameter descriptions: parsing, ranges, defaults, canonical text, spec strings.

#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/core/param_spec.hpp"

namespace stablerl {
namespace {

std::string error_text(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

ParamSchema example() {
  return {ParamDef("C", ParamType::kInt).def(std::int64_t{4}).at_least(1).doc("width"),
          ParamDef("gamma", ParamType::kDouble).def(0.9).open_range(0, 1),
          ParamDef("lambda", ParamType::kDoubleList)
              .def(std::vector<double>{0.3, 0.3})
              .range(0, 1, true, false)
              .min_size(2),
          ParamDef("init", ParamType::kDoubleList).derived().at_least(0).integral(),
          ParamDef("reward", ParamType::kChoice)
              .choices({"bounded", "linear"})
              .def(std::string("bounded")),
          ParamDef("draw_leaves", ParamType::kBool),
          ParamDef("seed", ParamType::kUInt).def(std::int64_t{1}),
          ParamDef("order", ParamType::kIntList).derived()};
}

TEST(ParamSpec, ResolveFillsDefaultsAndParsesTypedValues) {
  const Params p = example().resolve({{"C", "8"}, {"lambda", "0.5, 0.25"}}, "model x");
  EXPECT_EQ(p.integer("C"), 8);
  EXPECT_DOUBLE_EQ(p.real("gamma"), 0.9);
  EXPECT_EQ(p.list("lambda"), (std::vector<double>{0.5, 0.25}));
  EXPECT_FALSE(p.has("init"));  // derived and not given
  EXPECT_EQ(p.text("reward"), "bounded");
  EXPECT_FALSE(p.flag("draw_leaves"));
  EXPECT_EQ(p.count("seed"), 1u);
  // Canonical text: what summaries record, and what parses back to the same value.
  EXPECT_EQ(p.texts().at("lambda"), "0.5,0.25");
  EXPECT_EQ(p.texts().at("draw_leaves"), "false");
  EXPECT_EQ(p.texts().count("init"), 0u);
  const Params again = example().resolve(p.texts(), "model x");
  EXPECT_EQ(again.texts(), p.texts());
}

TEST(ParamSpec, ErrorsNameTheFieldTheValueAndWhatIsAllowed) {
  const ParamSchema s = example();
  EXPECT_EQ(error_text([&] {
              s.resolve({{"C", "0"}}, "x");
            }),
            "C: got '0', allowed: an integer >= 1");
  EXPECT_EQ(error_text([&] {
              s.resolve({{"C", "1.5"}}, "x");
            }),
            "C: got '1.5', allowed: an integer");
  EXPECT_EQ(error_text([&] {
              s.resolve({{"gamma", "1"}}, "x");
            }),
            "gamma: got '1', allowed: a number in (0, 1)");
  EXPECT_EQ(error_text([&] {
              s.resolve({{"lambda", "0.3,1.5"}}, "x");
            }),
            "lambda[2]: got '1.5', allowed: a number in (0, 1]");
  EXPECT_NE(error_text([&] {
              s.resolve({{"lambda", "0.3"}}, "x");
            }).find("at least 2"),
            std::string::npos);
  EXPECT_EQ(error_text([&] {
              s.resolve({{"init", "1.5"}}, "x");
            }),
            "init[1]: got '1.5', allowed: an integer >= 0");
  EXPECT_EQ(error_text([&] {
              s.resolve({{"reward", "quadratic"}}, "x");
            }),
            "reward: got 'quadratic', allowed: bounded or linear");
  EXPECT_EQ(error_text([&] {
              s.resolve({{"draw_leaves", "yes"}}, "x");
            }),
            "draw_leaves: got 'yes', allowed: true or false");
  EXPECT_NE(error_text([&] {
              s.resolve({{"colour", "red"}}, "model x");
            }).find("model x parameter: got 'colour', allowed: one of C, gamma, lambda"),
            std::string::npos);
  // A namer respells fields, e.g. as command-line flags.
  EXPECT_EQ(error_text([&] {
              s.resolve({{"C", "0"}}, "x", flag_name);
            }),
            "--C: got '0', allowed: an integer >= 1");
  for (const char* bad : {"nan", "inf", "", "1e400", "0x10"}) {
    EXPECT_THROW(s.resolve({{"gamma", bad}}, "x"), Error) << bad;
  }
}

TEST(ParamSpec, UnsignedValuesCoverTheWholeRange) {
  const ParamSchema s = example();
  EXPECT_EQ(s.resolve({{"seed", "18446744073709551615"}}, "x").count("seed"),
            18446744073709551615ull);
  EXPECT_EQ(s.resolve({{"seed", "9223372036854775808"}}, "x").count("seed"),
            9223372036854775808ull);
  EXPECT_EQ(s.resolve({{"seed", "1e6"}}, "x").count("seed"), 1000000u);
  EXPECT_THROW(s.resolve({{"seed", "-1"}}, "x"), Error);
  EXPECT_THROW(s.resolve({{"seed", "18446744073709551616"}}, "x"), Error);
}

TEST(ParamSpec, CheckValidatesTypedStructFieldsAgainstTheSameRanges) {
  const ParamSchema s = example();
  EXPECT_NO_THROW(s["gamma"].check(0.5));
  EXPECT_EQ(error_text([&] { s["gamma"].check(1.0); }),
            "gamma: got '1', allowed: a number in (0, 1)");
  EXPECT_EQ(error_text([&] {
              s["lambda"].check(std::vector<double>{0.2, 0.0});
            }),
            "lambda[2]: got '0', allowed: a number in (0, 1]");
  EXPECT_THROW(s["C"].check(std::int64_t{0}), Error);
}

TEST(ParamSpec, SameContractComparesTypeAndRange) {
  const ParamSchema s = example();
  ParamDef other("C", ParamType::kInt);
  other.def(std::int64_t{5}).at_least(1).doc("other help");
  EXPECT_TRUE(s["C"].same_contract(other));
  other.at_least(2);
  EXPECT_FALSE(s["C"].same_contract(other));
}

TEST(ParamSpec, ComponentSpecsParseNamesPositionalsAndKeyValues) {
  ComponentSpec a = parse_component_spec("two_queue", "model");
  EXPECT_EQ(a.name, "two_queue");
  EXPECT_TRUE(a.params.empty());
  ComponentSpec b = parse_component_spec("priority:2,1", "policy");
  EXPECT_EQ(b.name, "priority");
  EXPECT_EQ(b.positional, "2,1");
  // Lists in brackets or as the comma-separated tail of their key.
  ComponentSpec c = parse_component_spec("two_queue(lambda=[0.7, 0.155], mu=0.9,0.9)", "m");
  EXPECT_EQ(c.params.at("lambda"), "0.7,0.155");
  EXPECT_EQ(c.params.at("mu"), "0.9,0.9");
  ComponentSpec d = parse_component_spec("network(spec=\"my file(1).toml\")", "m");
  EXPECT_EQ(d.params.at("spec"), "my file(1).toml");
  for (const char* bad : {"", "two queue", "x(", "x(a=1", "x(a=1,a=2)", "x(=1)", "x([1])",
                          "x(a=[1,2],3)", "x:", "x(a=\"open)"}) {
    EXPECT_THROW(parse_component_spec(bad, "model"), Error) << bad;
  }
}

TEST(ParamSpec, FormattedSpecsParseBackToTheSameParameters) {
  const ParamMap params{{"lambda", "0.7,0.155"}, {"spec", "a b\"c.toml"}, {"C", "8"}};
  const std::string text = format_component_spec("x", params);
  EXPECT_EQ(text, "x(C=8,lambda=[0.7,0.155],spec=\"a b\\\"c.toml\")");
  ComponentSpec back = parse_component_spec(text, "m");
  EXPECT_EQ(back.name, "x");
  EXPECT_EQ(back.params, params);
  EXPECT_EQ(format_component_spec("x", {}), "x");
}

TEST(ParamSpec, FlagNamesAndQuotedArguments) {
  EXPECT_EQ(flag_name("H_max"), "--H-max");
  EXPECT_EQ(flag_name("slot_order"), "--slot-order");
  EXPECT_EQ(quote_argument("priority:2,1"), "priority:2,1");
  EXPECT_EQ(quote_argument("a b"), "'a b'");
  EXPECT_EQ(quote_argument("x';touch y;'"), "'x'\\'';touch y;'\\'''");
  EXPECT_EQ(quote_argument(""), "''");
}

TEST(ParamSpec, NamedTablesRefuseDuplicatesAndListEveryNameOnAMiss) {
  struct Entry {
    std::string name;
  };
  NamedTable<Entry> t("widget");
  t.add({"a"});
  t.add({"b"});
  EXPECT_THROW(t.add({"a"}), Error);
  EXPECT_EQ(error_text([&] { t.entry("c"); }), "widget: got 'c', allowed: one of a, b");
  EXPECT_EQ(t.names(), (std::vector<std::string>{"a", "b"}));
}

}  // namespace
}  // namespace stablerl
