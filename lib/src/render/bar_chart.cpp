// Bar charts through VTK's charts (vtkChartXY in a vtkContextView), rendered into the
// same OSMesa context as the 3-D scenes.

#include "osteoscale/render/render.h"
#include "osteoscale/core/atomic_file.h"

#include "osmesa_context.h"

#include "osteoscale/core/error.h"

#include <vtkAxis.h>
#include <vtkBrush.h>
#include <vtkChartLegend.h>
#include <vtkChartXY.h>
#include <vtkContextScene.h>
#include <vtkContextView.h>
#include <vtkDoubleArray.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkLookupTable.h>
#include <vtkNew.h>
#include <vtkPen.h>
#include <vtkPlot.h>
#include <vtkPlotBar.h>
#include <vtkPlotPoints.h>
#include <vtkRenderer.h>
#include <vtkStringArray.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>

#include <fmt/format.h>
#include <vtkSmartPointer.h>

#include <cmath>

namespace osteoscale {

namespace {

/// A white context view drawing into @p window, holding one titled XY chart, which the
/// view's scene keeps alive.
vtkChartXY* addChart(vtkContextView* view, const render_detail::SharedWindow& window, const std::string& title,
                     int title_size) {
  view->SetRenderWindow(window.get());
  view->GetRenderer()->SetViewport(window.viewport(0, 0, 1, 1).data());
  view->GetRenderer()->SetBackground(1.0, 1.0, 1.0);
  vtkNew<vtkChartXY> xy;
  view->GetScene()->AddItem(xy);
  xy->SetTitle(title);
  xy->GetTitleProperties()->SetFontSize(title_size);
  return xy;
}

}  // namespace

namespace {

/// The chart's data: one bar series coloured per bar through a two-entry lookup table
/// (ordinary, highlighted), and a marker series beside the bars.
struct ChartTable {
  vtkNew<vtkTable> table;
  vtkNew<vtkDoubleArray> ticks;
  vtkNew<vtkStringArray> labels;
  double top = 0.0;  ///< the largest value drawn
};

void fillChartTable(const BarChart& chart, ChartTable& data) {
  vtkNew<vtkDoubleArray> x, values, colour, marker_x, marker;
  x->SetName("index");
  // The columns have names of their own and the plots their legends as labels: VTK keeps
  // an empty column name as none, which vtkPlot::SetInputData cannot take.
  values->SetName("bar value");
  colour->SetName("highlight");
  marker_x->SetName("marker_index");
  marker->SetName("marker value");
  for (vtkDoubleArray* column : {x.Get(), values.Get(), colour.Get(), marker_x.Get(), marker.Get()}) {
    data.table->AddColumn(column);
  }
  data.table->SetNumberOfRows(static_cast<vtkIdType>(chart.bars.size()));
  for (std::size_t i = 0; i < chart.bars.size(); ++i) {
    const Bar& bar = chart.bars[i];
    const auto row = static_cast<vtkIdType>(i);
    const double value = std::isfinite(bar.value) ? bar.value : 0.0;
    data.table->SetValue(row, 0, static_cast<double>(i + 1));
    data.table->SetValue(row, 1, value);
    data.table->SetValue(row, 2, bar.highlighted ? 1.0 : 0.0);
    data.table->SetValue(row, 3, static_cast<double>(i + 1));  // on its own bar: beside it, it read as the next one's
    data.table->SetValue(row, 4, std::isfinite(bar.marker) ? bar.marker : 0.0);
    data.ticks->InsertNextValue(static_cast<double>(i + 1));
    data.labels->InsertNextValue(bar.label);
    data.top = std::max({data.top, value, std::isfinite(bar.marker) ? bar.marker : 0.0});
  }
}

void addBars(vtkChartXY* xy, const BarChart& chart, vtkTable* table, int font_size) {
  vtkPlotBar* bars = vtkPlotBar::SafeDownCast(xy->AddPlot(vtkChart::BAR));
  bars->SetInputData(table, 0, 1);
  bars->SetLabel(chart.bar_legend);
  vtkNew<vtkLookupTable> colours;
  colours->SetNumberOfTableValues(2);
  colours->SetRange(0.0, 1.0);
  colours->SetTableValue(0, 70 / 255.0, 120 / 255.0, 190 / 255.0, 1.0);
  colours->SetTableValue(1, 215 / 255.0, 40 / 255.0, 40 / 255.0, 1.0);
  colours->Build();
  bars->SetLookupTable(colours);
  bars->SelectColorArray("highlight");
  bars->ScalarVisibilityOn();
  // The legend's swatch takes the plot's own colour, not the lookup table's: the blue of
  // an unflagged bar, or it is drawn black.
  bars->SetColor(70, 120, 190, 255);
  vtkPlotPoints* markers = vtkPlotPoints::SafeDownCast(xy->AddPlot(vtkChart::POINTS));
  markers->SetInputData(table, 3, 4);
  markers->SetLabel(chart.marker_legend);
  markers->SetMarkerStyle(vtkPlotPoints::DIAMOND);
  markers->SetMarkerSize(static_cast<float>(font_size));
  markers->SetColor(20, 20, 20, 255);
}

void setAxes(vtkChartXY* xy, const BarChart& chart, const ChartTable& data, int font_size) {
  vtkAxis* bottom = xy->GetAxis(vtkAxis::BOTTOM);
  bottom->SetTitle(chart.x_title);
  bottom->SetCustomTickPositions(data.ticks, data.labels);
  bottom->SetBehavior(vtkAxis::FIXED);
  bottom->SetRange(0.3, static_cast<double>(chart.bars.size()) + 0.8);
  bottom->GetLabelProperties()->SetFontSize(font_size);
  bottom->GetLabelProperties()->SetOrientation(30.0);
  bottom->GetLabelProperties()->SetJustificationToRight();
  bottom->GetTitleProperties()->SetFontSize(font_size);
  vtkAxis* left = xy->GetAxis(vtkAxis::LEFT);
  left->SetTitle(chart.y_title);
  left->SetBehavior(vtkAxis::FIXED);
  left->SetRange(0.0, data.top > 0.0 ? 1.15 * data.top : 1.0);
  left->GetLabelProperties()->SetFontSize(font_size);
  left->GetTitleProperties()->SetFontSize(font_size);
}

}  // namespace

void renderBarChart(const BarChart& chart, ImageSize size, const std::filesystem::path& png, ImageWriter* writer) {
  if (chart.bars.empty()) throw InvalidArgumentError("nothing to chart: no bars");
  const render_detail::SharedWindow window(size.width, size.height);
  const int font_size = std::max(10, size.height / 45);
  ChartTable data;
  fillChartTable(chart, data);
  vtkNew<vtkContextView> view;
  vtkChartXY* xy = addChart(view, window, chart.title, static_cast<int>(1.3 * font_size));
  xy->SetShowLegend(true);
  xy->GetLegend()->GetLabelProperties()->SetFontSize(font_size);
  xy->SetBarWidthFraction(0.6f);
  addBars(xy, chart, data.table, font_size);
  setAxes(xy, chart, data, font_size);
  window.get()->Render();
  window.writePng(png, writer);
}

void renderLineChart(const LineChart& chart, ImageSize size, const std::filesystem::path& png) {
  writeFileAtomically(png, lineChartPng(chart, size));
}

std::string lineChartPng(const LineChart& chart, ImageSize size) {
  if (chart.series.empty()) throw InvalidArgumentError("nothing to chart: no series");
  // Sloping lines, smoothed by 8 samples a pixel (a study's images draw none: its bar charts
  // are upright bars and text).
  const render_detail::SharedWindow window(size.width, size.height, 8);
  const int font_size = std::max(10, size.height / 40);
  vtkNew<vtkContextView> view;
  vtkChartXY* xy = addChart(view, window, chart.title, static_cast<int>(1.2 * font_size));
  xy->SetShowLegend(chart.series.size() > 1);
  std::vector<vtkSmartPointer<vtkTable>> tables;
  for (const LineChart::Series& series : chart.series) {
    if (series.x.size() != series.y.size() || series.x.empty()) {
      throw InvalidArgumentError(fmt::format("chart series '{}' has {} x and {} y values", series.name, series.x.size(),
                                             series.y.size()));
    }
    auto table = vtkSmartPointer<vtkTable>::New();
    vtkNew<vtkDoubleArray> x, y;
    x->SetName("x");
    y->SetName("y");  // the series' name is the plot's label (an empty column name throws)
    table->AddColumn(x);
    table->AddColumn(y);
    table->SetNumberOfRows(static_cast<vtkIdType>(series.x.size()));
    for (std::size_t i = 0; i < series.x.size(); ++i) {
      table->SetValue(static_cast<vtkIdType>(i), 0, series.x[i]);
      table->SetValue(static_cast<vtkIdType>(i), 1, std::isfinite(series.y[i]) ? series.y[i] : 0.0);
    }
    const auto rgb = [](double c) { return static_cast<unsigned char>(std::lround(255.0 * c)); };
    vtkPlot* line = xy->AddPlot(vtkChart::LINE);
    line->SetInputData(table, 0, 1);
    line->SetLabel(series.name);
    line->SetColor(rgb(series.color.r), rgb(series.color.g), rgb(series.color.b), 255);
    line->SetWidth(2.0f);
    vtkPlotPoints* points = vtkPlotPoints::SafeDownCast(xy->AddPlot(vtkChart::POINTS));
    points->SetInputData(table, 0, 1);
    points->SetColor(rgb(series.color.r), rgb(series.color.g), rgb(series.color.b), 255);
    points->SetMarkerStyle(vtkPlotPoints::CIRCLE);
    points->SetMarkerSize(static_cast<float>(0.5 * font_size));
    points->SetLegendVisibility(false);
    tables.push_back(table);
  }
  vtkAxis* bottom = xy->GetAxis(vtkAxis::BOTTOM);
  bottom->SetTitle(chart.x_title);
  bottom->GetLabelProperties()->SetFontSize(font_size);
  bottom->GetTitleProperties()->SetFontSize(font_size);
  vtkAxis* left = xy->GetAxis(vtkAxis::LEFT);
  left->SetTitle(chart.y_title);
  left->GetLabelProperties()->SetFontSize(font_size);
  left->GetTitleProperties()->SetFontSize(font_size);
  window.get()->Render();
  return window.png();
}

}  // namespace osteoscale
